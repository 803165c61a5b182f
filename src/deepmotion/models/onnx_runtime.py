"""A checkpoint's network run by ONNX Runtime instead of PyTorch: ``load_policy(...,
runtime="onnx")``, ``deepmotion evaluate --runtime onnx``, ``deepmotion bench networks
--runtime onnx``.

The network is exported once, in memory (never to a file), when the policy is built: a graph
of batch 1 with every shape known, which ONNX Runtime folds further than the dynamic one (the
step of one robot, as on a robot), and the dynamic-batch graph of ``deepmotion export`` when a
step of several robots first comes. Each runs in its own session on one thread, sequentially,
each run with subnormal floats flushed to zero as the PyTorch path does
(:func:`deepmotion.models.fast.flush_denormals`, which sets the switch back after it).

Not the same bits as PyTorch: ONNX Runtime's convolutions and matrix products sum in another
order. Measured on ``deepmotion_plus`` (tests/models/test_onnx_runtime.py; docs/models.md):
the same headings, speeds and the state kept within 1e-6; the decision scores within 1e-6
of the network's log-probabilities, but where the clearance penalty acts (30 per metre of
missing clearance at ``safety_weight`` 3) a few 1e-5 apart, the float32 rounding of the
clearance's squared distances multiplied by it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from deepmotion.errors import DeepMotionError
from deepmotion.models.fast import flush_denormals
from deepmotion.models.onnx_export import onnx_bytes
from deepmotion.models.policy import active_rows, rows_action
from deepmotion.simulator.policy import Action, Observation

if TYPE_CHECKING:  # pragma: no cover
    from deepmotion.models.base import StateNetwork

# The one-line error of a runtime="onnx" without ONNX Runtime installed.
MISSING = (
    "the onnx runtime needs ONNX Runtime, which is not installed: pip install 'deepmotion[onnx]' "
    "(or run with the torch runtime, the default)"
)


def require_onnxruntime():
    """The ``onnxruntime`` module, or a one-line DeepMotionError saying how to install it."""
    try:
        import onnx  # noqa: F401  (the exporter writes the graph with it)
        import onnxruntime
    except ImportError:
        raise DeepMotionError(MISSING) from None
    return onnxruntime


def single_thread_session(model: bytes):
    """An ONNX Runtime session of the serialised graph ``model`` on one thread, its nodes run
    one after another (on the calling thread). Not ONNX Runtime's own flush-to-zero option,
    which leaves the switch on in the thread that made the session, for every later
    computation of the process: :class:`OnnxSteps` runs inside
    :func:`~deepmotion.models.fast.flush_denormals`, which sets it back."""
    ort = require_onnxruntime()
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    # every optimisation: on these 1-d convolutions the same outputs as ORT_ENABLE_EXTENDED
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    # no thread of the pool waits for work by spinning between runs (taking a core from the
    # rest of the step: the detour, the simulator)
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    options.add_session_config_entry("session.inter_op.allow_spinning", "0")
    return ort.InferenceSession(model, options, providers=["CPUExecutionProvider"])


class OnnxSteps:
    """``model``'s step (``(state, hidden) -> (scores, speed, hidden)``, numpy float32) in
    ONNX Runtime: the batch-1 graph for one state, the dynamic one (exported when first
    needed) for others; both kept in memory."""

    def __init__(self, model: StateNetwork, method: str):
        require_onnxruntime()
        self.model = model.eval()
        self.method = method
        self.recurrent = bool(model.recurrent)
        self.single = single_thread_session(onnx_bytes(self.model, method=method, batch=1))
        self.names = [o.name for o in self.single.get_outputs()]
        self.general = None

    def __call__(
        self, state: np.ndarray, hidden: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        feeds = {"state": state}
        if self.recurrent:
            feeds["hidden"] = hidden
        if len(state) == 1:
            session = self.single
        else:
            if self.general is None:
                self.general = single_thread_session(onnx_bytes(self.model, method=self.method))
            session = self.general
        with flush_denormals():  # as the PyTorch path (a trained network's subnormal weights)
            outputs = session.run(self.names, feeds)
        return outputs[0], outputs[1], outputs[2] if self.recurrent else None


class OnnxNetworkPolicy:
    """:class:`~deepmotion.models.policy.NetworkPolicy`'s policy (the same episodes, rows
    and clipping; the recurrent state carried the same way) with the network run by
    :class:`OnnxSteps`."""

    def __init__(self, model: StateNetwork, name: str, method: str):
        self.name = name
        self.steps = OnnxSteps(model, method)
        self.hidden: np.ndarray | None = None
        self.n_episodes = 0

    def reset(self, n_episodes: int) -> None:
        if n_episodes < 0:
            raise DeepMotionError(f"reset needs n_episodes >= 0, got {n_episodes}")
        self.n_episodes = n_episodes
        hidden = self.steps.model.initial_hidden(n_episodes)
        self.hidden = None if hidden is None else hidden.numpy().copy()

    def act(self, observation: Observation) -> Action:
        state, rows = active_rows(observation, self.n_episodes, self.name)
        n = len(state)
        if len(rows) == 0:
            return Action(heading_deg=np.zeros(n), speed_mps=np.zeros(n))
        if len(rows) == n:  # every episode (one robot): no rows to pick
            scores, speed, self.hidden = self.steps(state, self.hidden)
        else:
            hidden = None if self.hidden is None else self.hidden[rows]
            scores, speed, hidden = self.steps(state[rows], hidden)
            if self.hidden is not None:
                self.hidden[rows] = hidden
        return rows_action(n, rows, scores.argmax(axis=-1) + 0.5, speed)
