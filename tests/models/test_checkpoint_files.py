"""Files that are not sound deepmotion checkpoints: our own one-line message, never PyTorch's
advice to load them unsafely, and never weights that are not finite."""

from __future__ import annotations

import collections
from pathlib import Path

import numpy as np
import pytest
import torch

from deepmotion.cli.main import main
from deepmotion.errors import DeepMotionError
from deepmotion.models.checkpoint import load_checkpoint, save_checkpoint
from deepmotion.models.registry import build_model
from tests.models.tiny import TINY


class NotPlain:
    """Pickled by its module and name: a global ``weights_only=True`` refuses."""


def _export(checkpoint: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> str:
    pytest.importorskip("onnx")
    out = tmp_path / "out.onnx"
    assert main(["export", "--checkpoint", str(checkpoint), "--onnx", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and str(checkpoint) in err
    assert not out.exists()
    return err


@pytest.mark.parametrize(
    "content",
    [
        {"weights": np.zeros(3)},
        {"format": "deepmotion-checkpoint", "extra": NotPlain()},
        collections.Counter(a=1),
    ],
    ids=["numpy", "class", "counter"],
)
@pytest.mark.slow
def test_a_file_of_python_objects_is_refused_without_pytorchs_advice(
    tmp_path: Path, capsys: pytest.CaptureFixture, content: object
) -> None:
    path = tmp_path / "foreign.pt"
    torch.save(content, path)
    with pytest.raises(DeepMotionError) as err:
        load_checkpoint(path)
    message = str(err.value)
    assert err.value.file == str(path) and "not a deepmotion checkpoint" in message
    assert "weights_only" not in message and "\n" not in message
    assert "weights_only" not in _export(path, tmp_path, capsys)


@pytest.mark.parametrize("data", [b"\x80\x02garbage" * 10, b"PK\x03\x04" + b"\0" * 100])
def test_garbage_is_a_damaged_file_without_pytorchs_advice(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "junk.pt"
    path.write_bytes(data)
    with pytest.raises(DeepMotionError, match="not a readable checkpoint") as err:
        load_checkpoint(path)
    assert "weights_only" not in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_a_checkpoint_with_non_finite_weights_is_refused_at_load(
    tmp_path: Path, capsys: pytest.CaptureFixture, bad: float
) -> None:
    torch.manual_seed(0)
    model = build_model("grp", TINY["grp"])
    name, tensor = list(model.state_dict().items())[3]
    with torch.no_grad():
        tensor.view(-1)[0] = bad
    path = save_checkpoint(tmp_path / "diverged.pt", model.eval(), TINY["grp"])
    with pytest.raises(DeepMotionError, match="not finite") as err:
        load_checkpoint(path)
    assert err.value.file == str(path) and name in str(err.value)
    assert "not finite" in _export(path, tmp_path, capsys)


def test_a_folder_given_as_checkpoint_is_named(tmp_path: Path) -> None:
    (tmp_path / "dir.pt").mkdir()
    with pytest.raises(DeepMotionError, match="is a folder") as err:
        load_checkpoint(tmp_path / "dir.pt")
    assert err.value.file == str(tmp_path / "dir.pt")
