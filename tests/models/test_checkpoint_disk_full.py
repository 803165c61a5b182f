"""A checkpoint that cannot be written (disk full) is one error naming the file and the cause,
not PyTorch's 'unexpected pos'; the checkpoint written before stays as it was."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from deepmotion.errors import DeepMotionError
from deepmotion.models.checkpoint import save_checkpoint
from deepmotion.models.registry import build_model
from tests.models.tiny import TINY


class FullDisk:
    """A file whose writes fail with ENOSPC once ``room`` bytes are written, as a full disk's."""

    def __init__(self, fh, room: int):
        self._fh, self._room = fh, room

    def write(self, data) -> int:
        size = len(memoryview(data).cast("B"))
        if size > self._room:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._room -= size
        return self._fh.write(data)

    def __getattr__(self, name: str):
        return getattr(self._fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self._fh.close()


def test_a_checkpoint_on_a_full_disk_is_one_error_and_the_earlier_one_stays(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    model = build_model("emp", TINY["emp"])
    path = save_checkpoint(tmp_path / "best.pt", model, TINY["emp"])
    before = path.read_bytes()
    real = os.fdopen
    monkeypatch.setattr("deepmotion.io.os.fdopen", lambda *a, **k: FullDisk(real(*a, **k), 1000))
    with pytest.raises(DeepMotionError) as err:
        save_checkpoint(path, build_model("emp", TINY["emp"]), TINY["emp"])
    message = str(err.value)
    assert err.value.file == str(path) and "\n" not in message
    assert "No space left on device" in message and "unexpected pos" not in message, message
    assert path.read_bytes() == before  # the earlier checkpoint, intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best.pt"]  # no temporary file left


def test_a_training_state_on_a_full_disk_is_one_error_naming_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from deepmotion.training.state import save_state

    real = os.fdopen
    monkeypatch.setattr("deepmotion.io.os.fdopen", lambda *a, **k: FullDisk(real(*a, **k), 10))

    class State:
        def to_payload(self, config, model):
            return {"config": config, "model": model, "weights": list(range(1000))}

    with pytest.raises(DeepMotionError, match="No space left on device") as err:
        save_state(tmp_path / "last.pt", State(), {}, {})
    assert err.value.file == str(tmp_path / "last.pt")
    assert list(tmp_path.iterdir()) == []
