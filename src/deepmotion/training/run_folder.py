"""A training run's folder: which files are its own, and where a new run may start."""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from deepmotion.errors import DeepMotionError
from deepmotion.io import PROBE_PREFIX
from deepmotion.locking import LOCK_NAME

# The files a run writes into its folder (besides the lock file and temporary files).
RUN_FILES = ("split.json", "last.pt", "best.pt", "metrics.json", "training_curve.png")
# What a run killed before the end of its first epoch leaves (no last.pt yet): split.json is
# written at the start, best.pt before last.pt; metrics.json and the curve only after last.pt.
FIRST_EPOCH_FILES = ("split.json", "best.pt")


# deepmotion_plus also keeps the states of each rollout round until it finishes.
ROLLOUT_FILES = re.compile(r"rollouts_[0-9]+\.npz")


def is_run_file(name: str) -> bool:
    """True for a file a training run writes into its folder (or a temporary one of them)."""
    if name.endswith(".tmp") and name.startswith("."):
        name = name[1:].rsplit(".", 2)[0]
    return name in RUN_FILES or ROLLOUT_FILES.fullmatch(name) is not None


def check_new_run_folder(out_dir: Path) -> None:
    """A new run starts only in a folder holding nothing but what an earlier run, killed
    before it finished its first epoch, can leave (split.json, best.pt, temporary files, the
    lock file): anything else is the user's, and is never overwritten."""
    foreign = sorted(
        p.name
        for p in out_dir.iterdir()
        if p.name not in FIRST_EPOCH_FILES
        and p.name != LOCK_NAME
        and not p.name.startswith(PROBE_PREFIX)
        and not (p.name.endswith(".tmp") and is_run_file(p.name))
    )
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise DeepMotionError(
            f"holds files that are not a training run's own ({shown}); nothing was changed. "
            "Choose a new or empty --out folder",
            file=out_dir,
        )


@contextmanager
def split_removed_on_failure(out_dir: Path, written: bool) -> Iterator[None]:
    """The block of a new run that has just ``written`` its split.json: if the block fails
    before the run's first epoch (or round) ends (no last.pt yet), that split.json is removed
    again, so that a failed start leaves no half-made run folder. Only what this run made
    goes: a split.json that was there before it is kept."""
    try:
        yield
    except BaseException:
        if written and not (out_dir / "last.pt").exists():
            (out_dir / "split.json").unlink(missing_ok=True)
        raise
