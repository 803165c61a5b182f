"""Output folders: never written into when they hold something, unless asked."""

from __future__ import annotations

from pathlib import Path

from deepmotion.errors import DeepMotionError


def check_out_dir(out_dir: str | Path, *, overwrite: bool) -> Path:
    """``out_dir`` if it is new or empty, or if ``overwrite``; never deletes anything."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise DeepMotionError("exists and is not a folder; choose another --out", file=out)
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise DeepMotionError(
            "already exists and is not empty; choose a new --out folder or pass --overwrite "
            "(files of the same name are replaced, nothing else is deleted)",
            file=out,
        )
    out.mkdir(parents=True, exist_ok=True)
    return out
