"""Advisory folder locks: one deepmotion command writes a folder at a time.

A lock is an exclusive, non-blocking ``fcntl.flock`` on a lock file (``.deepmotion.lock`` in
an output folder). The kernel releases it when the holder's process ends, however it ends
(kill -9 included), so a lock is never left stale; the file itself is removed on a clean
release and ignored by every emptiness check when a killed process leaves it behind. Other
programs are not stopped (the lock is advisory). On systems without ``fcntl`` nothing is
locked.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from deepmotion.errors import DeepMotionError

try:  # POSIX only
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

LOCK_NAME = ".deepmotion.lock"


def try_lock(path: str | Path) -> int | None:
    """An open file descriptor holding the lock on ``path`` (created if missing), or None if
    another open file (any process, this one included) holds it."""
    path = Path(path)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            if fcntl is not None:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        except BaseException:
            os.close(fd)
            raise
        # The previous holder may have removed the file between our open and flock: then we
        # hold a lock on a deleted file, which protects nothing. Start again in that case.
        try:
            if os.path.samestat(os.fstat(fd), os.stat(path)):
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)


def release(fd: int, path: str | Path) -> None:
    """Remove the lock file (while still holding it, so nobody locks a file about to go),
    then release the lock."""
    try:
        Path(path).unlink(missing_ok=True)
    finally:
        os.close(fd)


def is_locked(path: str | Path) -> bool:
    """True if another open file holds the lock on ``path``; False if nobody does (or the
    file does not exist). Never creates ``path``."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDWR | os.O_CLOEXEC)
    except FileNotFoundError:
        return False
    try:
        if fcntl is None:  # pragma: no cover - Windows
            return False
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # closing drops the lock this probe may have taken


@contextmanager
def folder_lock(folder: str | Path) -> Iterator[Path]:
    """Hold the lock of ``folder`` (an existing folder) for the block; a DeepMotionError naming
    the folder if another deepmotion command holds it. Yields the lock file's path."""
    folder = Path(folder)
    path = folder / LOCK_NAME
    try:
        fd = try_lock(path)
    except OSError as err:
        raise DeepMotionError(
            f"cannot create the lock file {LOCK_NAME} here ({err.strerror or err}); "
            "choose a folder you can write",
            file=folder,
        ) from None
    if fd is None:
        raise DeepMotionError(
            "another deepmotion command is writing this folder; wait for it to finish or "
            "choose another folder",
            file=folder,
        )
    try:
        yield path
    finally:
        release(fd, path)
