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
from deepmotion.simulator.policy import Action, Observation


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
            raise DeepMotionError(
                f"ONNX Runtime cannot load the model ({err})", file=onnx_path
            ) from None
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
        outputs = self.session.run(None, feeds)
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
