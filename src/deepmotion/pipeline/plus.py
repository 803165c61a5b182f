"""``deepmotion_plus`` in the commands: its training config from command-line values, and its
run folder under the same rules as the paper networks' (``train`` and ``reproduce``).

The trainer itself (:func:`deepmotion.training.plus_train.train_plus`) is used as it is: it
trains in rounds (``round_epochs``: the epochs of round 0, then of each rollout round), keeps
the round with the best closed-loop validation score as ``best.pt`` and saves ``last.pt`` after
every epoch, from which ``resume`` continues an interrupted run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

from deepmotion.data.scene import Scene
from deepmotion.data.split import Split
from deepmotion.errors import DeepMotionError
from deepmotion.io import output_dir
from deepmotion.locking import folder_lock
from deepmotion.models.plus import PlusConfig
from deepmotion.training.plus_train import METHOD, PlusTrainConfig, train_plus
from deepmotion.training.run_folder import check_new_run_folder

PLUS = METHOD
# ``on_round_end(round, row)``; returning False stops the run after that round.
RoundCallback = Callable[[int, dict[str, Any]], "bool | None"]


def plus_train_config(**values: Any) -> PlusTrainConfig:
    """A :class:`PlusTrainConfig` of ``values`` over its defaults; a value for a field the
    trainer does not have is one error naming it (its fields are the trainer's to change)."""
    names = {f.name for f in dataclasses.fields(PlusTrainConfig)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise DeepMotionError(
            f"the deepmotion_plus trainer has no setting {', '.join(unknown)} "
            f"(PlusTrainConfig has {', '.join(sorted(names))})"
        )
    return PlusTrainConfig(**values)


def train_plus_run(
    config: PlusTrainConfig,
    scenes: list[Scene],
    out_dir: str | Path,
    *,
    split: Split | None = None,
    model_config: PlusConfig | None = None,
    progress: bool = True,
    on_round_end: RoundCallback | None = None,
    resume: bool = False,
) -> Path:
    """Train ``deepmotion_plus`` (``model_config``: its sizes and decision settings, default
    ``PlusConfig()``) into ``out_dir`` (created, probed for writing and locked while
    the run writes it, as ``train_run`` does); the path of ``best.pt``. A folder holding a run
    already (unless ``resume``: then it goes on from its ``last.pt``), or files that are not a
    run's own, is refused before any work."""
    out_dir = Path(out_dir)
    with output_dir(out_dir, what="--out"), folder_lock(out_dir):
        if not resume:
            if any((out_dir / n).exists() for n in ("best.pt", "metrics.json", "last.pt")):
                raise DeepMotionError(
                    "a training run is already here; pass --resume to continue it or choose "
                    "another --out",
                    file=out_dir,
                )
            check_new_run_folder(out_dir)
        return train_plus(
            config,
            scenes,
            out_dir,
            split=split,
            model_config=model_config,
            progress=progress,
            on_round_end=on_round_end,
            resume=resume,
        )
