"""Atomic file writes and output locations: nothing a user made is ever left half-written.

``write_atomic`` and ``write_with`` write through a temporary file and a rename.
``output_dir`` and ``output_file`` check an output location BEFORE any work: the folder is
created (with its missing parents) and a probe file is written and removed there, so an
unwritable or impossible path (read-only, a file where a folder is expected, a path under a
file) is one error naming it; folders they created are removed again if the block fails and
leaves them empty.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from deepmotion.errors import DeepMotionError

PROBE_PREFIX = ".deepmotion-probe."


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file's bytes, as hex."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def write_atomic(path: str | Path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename."""
    payload = data.encode() if isinstance(data, str) else data
    return write_with(path, lambda fh: fh.write(payload))


def write_with(path: str | Path, writer: Callable[[Any], object]) -> Path:
    """Call ``writer(binary_file)`` on a temporary file next to ``path``, then rename it there."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            writer(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_current_umask())  # mkstemp makes 0600; use the usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def json_safe(value: Any) -> Any:
    """A JSON-safe value: NaN and inf floats become None (in nested dicts, lists and tuples too;
    tuples become lists)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


def write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON, atomically."""
    return write_atomic(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


# ---------------------------------------------------------------------------- output locations
def _blocking_file(folder: Path) -> Path | None:
    """The nearest existing ancestor of ``folder`` (itself included) that is not a folder."""
    for p in (folder, *folder.parents):
        if p.exists() or p.is_symlink():
            return None if p.is_dir() else p
    return None


def prepare_dir(folder: str | Path, *, what: str = "--out") -> list[Path]:
    """Create ``folder`` (and missing parents) and check that a file can be written in it.

    Returns the folders this call created, outermost first (see :func:`remove_empty_dirs`).
    Raises a DeepMotionError naming the folder when it cannot be used, having removed what it
    created.
    """
    folder = Path(folder)
    blocking = _blocking_file(folder)
    if blocking == folder:
        raise DeepMotionError(f"exists and is not a folder; choose another {what}", file=folder)
    if blocking is not None:
        raise DeepMotionError(
            f"cannot be created: {blocking} is a file, not a folder; choose another {what}",
            file=folder,
        )
    missing = [p for p in (folder, *folder.parents) if not p.exists()][::-1]
    created: list[Path] = []
    try:
        for p in missing:
            p.mkdir()
            created.append(p)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=PROBE_PREFIX)
        try:
            os.write(fd, b"x")
        finally:
            os.close(fd)
            Path(probe).unlink(missing_ok=True)
    except OSError as err:
        remove_empty_dirs(created)
        reason = err.strerror or type(err).__name__
        raise DeepMotionError(
            f"cannot write here ({reason}); choose another {what}", file=folder
        ) from None
    return created


def remove_empty_dirs(created: list[Path]) -> None:
    """Remove the folders of ``created`` (outermost first) that are empty, innermost first."""
    for p in reversed(created):
        try:
            p.rmdir()
        except OSError:
            return  # not empty (or gone): its parents are not empty either


@contextmanager
def output_dir(folder: str | Path, *, what: str = "--out") -> Iterator[Path]:
    """:func:`prepare_dir`, then the block; folders created here and left empty by a failing
    block are removed again."""
    folder = Path(folder)
    created = prepare_dir(folder, what=what)
    try:
        yield folder
    except BaseException:
        remove_empty_dirs(created)
        raise


@contextmanager
def output_file(
    path: str | Path, *, overwrite: bool = False, what: str = "--out"
) -> Iterator[Path]:
    """An output file's location, checked before the work: not a folder, not an existing file
    unless ``overwrite``, in a folder that can be written (:func:`output_dir`)."""
    path = Path(path)
    if path.is_dir():
        raise DeepMotionError(f"is a folder; give {what} a file path", file=path)
    if path.exists() and not overwrite:
        raise DeepMotionError(
            f"already exists; pass --overwrite to replace it or choose another {what}", file=path
        )
    with output_dir(path.parent, what=what):
        yield path
