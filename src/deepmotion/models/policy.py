"""A trained network as a simulator :class:`~deepmotion.simulator.policy.Policy`.

The protocol itself (``name``, ``reset(n_episodes)``, ``act(observation) -> Action``, what each
is called with and must return) is documented where it is defined,
:class:`deepmotion.simulator.policy.Policy`; a planner of your own implements the same three
members and is scored beside the networks with ``deepmotion evaluate --policy``.

Heading convention: the argmax bin ``k`` covers ``[k, k + 1)`` degrees (labels and the target
one-hot use ``floor`` of the angle), so the policy heads for the bin centre, ``k + 0.5`` degrees;
heading for ``k`` would bias every move by half a degree clockwise.
"""

from __future__ import annotations

import numpy as np
import torch

from deepmotion.errors import DeepMotionError
from deepmotion.models.base import StateNetwork
from deepmotion.models.fast import fast_inference, flush_denormals, small_batch_context
from deepmotion.models.names import RUNTIMES
from deepmotion.simulator.policy import Action, Observation


class NetworkPolicy:
    """Drives a batch of robots with ``model``; carries the recurrent state across steps.

    ``reset(n)`` starts ``n`` episodes with zero recurrent state. ``act`` runs the network (eval
    mode, no autograd) on the active episodes only; an episode that has ended keeps its state,
    gets heading 0 and speed 0, and its (possibly stale) observation is never read. Speeds are
    clipped at 0 m/s (the simulator clips the top). With ``fast=True`` the network runs through
    :func:`deepmotion.models.fast.fast_inference` (same outputs, folded batch norm). The
    network runs with subnormal floats flushed to zero
    (:func:`deepmotion.models.fast.flush_denormals`: same outputs, up to 3x faster for a
    trained ``deepmotion_plus``).
    """

    def __init__(self, model: StateNetwork, name: str, device: str = "cpu", *, fast: bool = True):
        self.name = name
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.net = fast_inference(self.model) if fast else self.model
        self.hidden: torch.Tensor | None = None
        self.n_episodes = 0

    def reset(self, n_episodes: int) -> None:
        if n_episodes < 0:
            raise DeepMotionError(f"reset needs n_episodes >= 0, got {n_episodes}")
        self.n_episodes = n_episodes
        self.hidden = self.model.initial_hidden(n_episodes)
        if self.hidden is not None:
            self.hidden = self.hidden.to(self.device)

    def act(self, observation: Observation) -> Action:
        state, rows = active_rows(observation, self.n_episodes, self.name)
        n = len(state)
        if len(rows) == 0:
            return Action(heading_deg=np.zeros(n), speed_mps=np.zeros(n))
        everyone = len(rows) == n
        x = torch.from_numpy(state if everyone else state[rows]).to(self.device)
        index = None if everyone else torch.from_numpy(rows).to(self.device)
        with torch.inference_mode(), small_batch_context(len(rows)), flush_denormals():
            hidden = self.hidden if index is None or self.hidden is None else self.hidden[index]
            logits, speed, hidden = self.net(x, hidden)
            if self.hidden is not None and hidden is not None:
                self.hidden = hidden if index is None else self.hidden.index_copy(0, index, hidden)
        return rows_action(n, rows, logits.argmax(dim=-1).cpu().numpy() + 0.5, speed.cpu().numpy())


def active_rows(
    observation: Observation, n_episodes: int, name: str
) -> tuple[np.ndarray, np.ndarray]:
    """The states (N, 2, 721) float32 of ``observation`` and the rows of its active episodes;
    a DeepMotionError if N is not the ``n_episodes`` of the last ``reset``."""
    state = np.asarray(observation.state, dtype=np.float32)
    if state.shape[0] != n_episodes:
        raise DeepMotionError(
            f"{name}: observation has {state.shape[0]} episodes but reset() was called for "
            f"{n_episodes}; call reset(n_episodes) at the start of each batch"
        )
    return state, np.flatnonzero(np.asarray(observation.active, dtype=bool))


def rows_action(n: int, rows: np.ndarray, heading_deg: np.ndarray, speed_mps: np.ndarray) -> Action:
    """The :class:`Action` of ``n`` episodes from the headings and speeds of their active
    ``rows`` (speeds clipped at 0 m/s); heading 0 and speed 0 for the others."""
    speed = np.maximum(speed_mps, 0.0)
    if len(rows) == n:  # every episode (one robot): no rows to pick
        return Action(heading_deg=heading_deg, speed_mps=speed.astype(np.float64))
    heading_all, speed_all = np.zeros(n), np.zeros(n)
    heading_all[rows] = heading_deg
    speed_all[rows] = speed
    return Action(heading_deg=heading_all, speed_mps=speed_all)


def runtime_policy(
    model: StateNetwork,
    name: str,
    method: str,
    runtime: str = "torch",
    *,
    device: str = "cpu",
    fast: bool = True,
):
    """``model``'s policy named ``name``, its network run by ``runtime``
    (:data:`~deepmotion.models.names.RUNTIMES`): ``"torch"``, a :class:`NetworkPolicy`
    (``device``, ``fast``); ``"onnx"``, ONNX Runtime
    (:class:`~deepmotion.models.onnx_runtime.OnnxNetworkPolicy`, exported as ``method``)."""
    if runtime not in RUNTIMES:
        raise DeepMotionError(f"runtime must be one of {', '.join(RUNTIMES)}, got {runtime!r}")
    if runtime == "onnx":
        from deepmotion.models.onnx_runtime import OnnxNetworkPolicy

        return OnnxNetworkPolicy(model, name, method)
    return NetworkPolicy(model, name, device=device, fast=fast)
