"""Output folders: never written into when they hold something, unless asked; one command at a
time (a folder lock, :mod:`deepmotion.locking`)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from deepmotion.errors import DeepMotionError
from deepmotion.io import output_dir
from deepmotion.locking import LOCK_NAME, folder_lock


def holds_files(folder: Path) -> bool:
    """True if ``folder`` holds anything besides a lock file a killed command left behind."""
    return any(p.name != LOCK_NAME for p in folder.iterdir())


def check_out_dir(out_dir: str | Path, *, overwrite: bool) -> Path:
    """``out_dir`` if it is new or empty, or if ``overwrite``; creates and deletes nothing."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise DeepMotionError("exists and is not a folder; choose another --out", file=out)
    if out.is_dir() and holds_files(out) and not overwrite:
        raise DeepMotionError(
            "already exists and is not empty; choose a new --out folder or pass --overwrite "
            "(files of the same name are replaced, nothing else is deleted)",
            file=out,
        )
    return out


@contextmanager
def open_out_dir(out_dir: str | Path, *, overwrite: bool) -> Iterator[Path]:
    """The output folder of a command, for the block: checked (:func:`check_out_dir`), created
    and probed for writing before any work, and locked while the block writes it. A folder
    created here is removed again if the block fails before writing anything into it."""
    out = check_out_dir(out_dir, overwrite=overwrite)
    with output_dir(out, what="--out"), folder_lock(out):
        check_out_dir(out, overwrite=overwrite)  # again, now that nobody else writes it
        yield out
