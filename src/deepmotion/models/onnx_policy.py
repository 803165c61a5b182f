"""A :class:`~deepmotion.simulator.policy.Policy` that runs an exported ONNX network.

No PyTorch at run time: ONNX Runtime only (the ``onnx`` extra). The file must come from
``deepmotion export``; its metadata says whether the network is recurrent and the shape of its
state, which this policy carries across steps exactly as :class:`NetworkPolicy` does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deepmotion.errors import DeepMotionError
from deepmotion.models.onnx_export import read_metadata
from deepmotion.models.onnx_interface import (
    DIRECTION_LOGITS,
    HIDDEN_INPUT,
    HIDDEN_OUTPUT,
    SPEED,
    STATE,
)
from deepmotion.simulator.encoding import N_BINS, STATE_WIDTH
from deepmotion.simulator.policy import Action, Observation

FLOAT = "tensor(float)"


def _shape_text(shape: list[object]) -> str:
    return "(" + ", ".join("B" if not isinstance(d, int) else str(d) for d in shape) + ")"


def check_graph(
    session: object, hidden_shape: tuple[int, ...] | None, path: str | Path
) -> list[str]:
    """Check the session's inputs and outputs against what the metadata promises (the
    graph of :mod:`deepmotion.models.onnx_export`); the output names in the order
    :class:`OnnxPolicy` reads them. A DeepMotionError naming ``path`` on any disagreement."""
    recurrent = hidden_shape is not None
    want_in = {STATE.name: (2, STATE_WIDTH)}
    want_out = {DIRECTION_LOGITS.name: (N_BINS,), SPEED.name: ()}
    if recurrent:
        want_in[HIDDEN_INPUT] = tuple(hidden_shape)
        want_out[HIDDEN_OUTPUT] = tuple(hidden_shape)
    kind = f"recurrent, state {hidden_shape}" if recurrent else "not recurrent"
    for what, args, want in (
        ("input", session.get_inputs(), want_in),  # type: ignore[attr-defined]
        ("output", session.get_outputs(), want_out),  # type: ignore[attr-defined]
    ):
        have = {a.name: a for a in args}
        if set(have) != set(want):
            raise DeepMotionError(
                f"the graph's {what}s are {sorted(have)}, but its deepmotion metadata ({kind}) "
                f"needs {sorted(want)}; re-export it with 'deepmotion export'",
                file=path,
            )
        for name, dims in want.items():
            arg = have[name]
            shape = list(arg.shape)
            fits = (
                arg.type == FLOAT
                and len(shape) == 1 + len(dims)
                and all(
                    not isinstance(d, int) or d == w for d, w in zip(shape[1:], dims, strict=True)
                )
            )
            if not fits:
                expected = _shape_text(["B", *dims])
                raise DeepMotionError(
                    f"the graph's {what} {name!r} is {arg.type} {_shape_text(shape)}, but its "
                    f"deepmotion metadata ({kind}) needs float32 {expected}; re-export it with "
                    "'deepmotion export'",
                    file=path,
                )
    return list(want_out)


class OnnxPolicy:
    """Heading = centre of the argmax direction bin (degrees), speed = max(output, 0) m/s."""

    def __init__(self, onnx_path: str | Path, *, name: str | None = None):
        import onnxruntime

        meta = read_metadata(onnx_path)
        self.method = str(meta["method"])
        self.name = name or f"{self.method}@onnx"
        self.hidden_shape = tuple(meta["hidden_shape"]) if meta["recurrent"] else None
        try:
            self.session = onnxruntime.InferenceSession(
                str(onnx_path), providers=["CPUExecutionProvider"]
            )
        except Exception as err:  # onnxruntime raises its own unrelated types
            reason = (str(err).splitlines() or [type(err).__name__])[0]
            raise DeepMotionError(
                f"ONNX Runtime cannot load the model ({reason})", file=onnx_path
            ) from None
        self.output_names = check_graph(self.session, self.hidden_shape, onnx_path)
        self.hidden: np.ndarray | None = None

    def reset(self, n_episodes: int) -> None:
        self.hidden = (
            None
            if self.hidden_shape is None
            else np.zeros((n_episodes, *self.hidden_shape), dtype=np.float32)
        )

    def act(self, observation: Observation) -> Action:
        feeds = {"state": np.ascontiguousarray(observation.state, dtype=np.float32)}
        if self.hidden_shape is not None:
            if self.hidden is None or len(self.hidden) != len(observation.state):
                raise DeepMotionError("OnnxPolicy.act: call reset(n_episodes) first")
            feeds["hidden"] = self.hidden
        outputs = self.session.run(self.output_names, feeds)
        logits, speed = outputs[0], outputs[1]
        if self.hidden_shape is not None:
            # Ended episodes keep their state; their observations are stale and never read.
            self.hidden = np.where(
                observation.active.reshape(-1, *([1] * len(self.hidden_shape))),
                outputs[2],
                self.hidden,
            ).astype(np.float32)
        heading = np.argmax(logits, axis=1).astype(np.float64) + 0.5
        return Action(heading_deg=heading, speed_mps=np.maximum(speed.astype(np.float64), 0.0))
