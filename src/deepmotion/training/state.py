"""What a training run carries from epoch to epoch, and its file ``last.pt``.

``last.pt`` holds everything ``--resume`` needs: the epoch reached, the history, the
early-stopping bookkeeping, the optimiser state, both random generators' states and the model
(as a checkpoint). Plain values only, so it loads with ``torch.load(..., weights_only=True)``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from deepmotion.errors import DeepMotionError
from deepmotion.io import write_with

STATE_FORMAT = "deepmotion-train-state"
STATE_VERSION = 1


@dataclass
class TrainState:
    """The loop's state after ``epoch`` epochs (0: a new run)."""

    numpy_rng: dict[str, Any]  # numpy Generator state: epoch order and rotations
    torch_rng: torch.Tensor  # torch Generator state: dropout masks
    epoch: int = 0
    history: list[dict[str, Any]] = field(default_factory=list)
    best_val: float = math.inf  # lowest watched loss so far (validation, else training)
    best_epoch: int = 0
    bad_epochs: int = 0  # epochs since the best one
    finished: bool = False
    stopped: str = ""  # why the run finished
    train_time_s: float = 0.0
    optimizer: dict[str, Any] | None = None

    def to_payload(self, config: dict[str, Any], model: dict[str, Any]) -> dict[str, Any]:
        """The ``last.pt`` dict: this state plus the run config and the model checkpoint."""
        payload = dataclasses.asdict(self)
        payload.update(format=STATE_FORMAT, version=STATE_VERSION, config=config, model=model)
        return payload

    @classmethod
    def from_payload(cls, payload: dict[str, Any], path: str | Path) -> TrainState:
        if payload.get("format") != STATE_FORMAT or payload.get("version") != STATE_VERSION:
            raise DeepMotionError("not a deepmotion training state (last.pt)", file=path)
        names = [f.name for f in dataclasses.fields(cls)]
        missing = [n for n in names if n not in payload]
        if missing or not isinstance(payload.get("config"), dict) or "model" not in payload:
            raise DeepMotionError(
                f"a damaged training state: it lacks {', '.join(missing) or 'config/model'}; "
                "start a new run in another --out folder",
                file=path,
            )
        return cls(**{n: payload[n] for n in names})


def save_state(
    path: Path, state: TrainState, config: dict[str, Any], model: dict[str, Any]
) -> None:
    """Write ``last.pt`` atomically."""
    payload = state.to_payload(config, model)
    write_with(path, lambda fh: torch.save(payload, fh))
