"""``export --opset``: only the opsets the installed exporter supports, and a network that
cannot be written at a supported opset, are one clear error each; no file is written."""

from __future__ import annotations

from pathlib import Path

import pytest

from deepmotion.cli.main import main
from deepmotion.models.checkpoint import save_checkpoint
from deepmotion.models.onnx_export import supported_opsets
from tests.export.test_onnx import small_model
from tests.helpers import one_line_error
from tests.models.tiny import TINY

pytest.importorskip("onnx")


def _checkpoint(tmp_path: Path, method: str) -> Path:
    return save_checkpoint(tmp_path / f"{method}.pt", small_model(method), TINY[method])


def test_the_supported_opsets_are_the_torchscript_exporters() -> None:
    opsets = supported_opsets()
    assert opsets.start == 7 and 17 in opsets and opsets.stop - 1 >= 17


@pytest.mark.parametrize("opset", ["1", "6", "999", "0", "-3"])
def test_an_opset_the_exporter_does_not_support_is_one_error(
    tmp_path: Path, capsys: pytest.CaptureFixture, opset: str
) -> None:
    opsets = supported_opsets()
    out = tmp_path / "model.onnx"
    argv = ["export", "--checkpoint", str(_checkpoint(tmp_path, "emp")), "--onnx", str(out)]
    assert main([*argv, "--opset", opset]) == 1
    one_line_error(capsys, "--opset", opset, f"{opsets.start}", f"{opsets.stop - 1}")
    assert not out.exists()


@pytest.mark.slow
def test_a_network_that_needs_a_later_opset_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "plus.onnx"
    argv = ["export", "--checkpoint", str(_checkpoint(tmp_path, "deepmotion_plus"))]
    assert main([*argv, "--onnx", str(out), "--opset", "9"]) == 1
    one_line_error(capsys, "deepmotion_plus", "opset 9", "13")
    assert not out.exists()
    assert main([*argv, "--onnx", str(out), "--opset", "13"]) == 0
    assert out.is_file()
