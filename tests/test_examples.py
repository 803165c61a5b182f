"""The examples run as a user would run them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("onnxruntime")
pytest.importorskip("gymnasium")
pytest.importorskip("onnx")

from deepmotion.models.onnx_export import export_model
from tests.export.test_onnx import small_model

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# Run the example with torch made unimportable: it must not need PyTorch at run time.
NO_TORCH = (
    "import runpy, sys; sys.modules['torch'] = None; sys.argv = sys.argv[1:]; "
    "runpy.run_path(sys.argv[0], run_name='__main__')"
)


@pytest.mark.parametrize("method", ["deepmotion_lstm", "grp", "deepmotion_plus"])
@pytest.mark.slow
def test_robot_control_loop_runs_without_torch(method, tmp_path):
    onnx_path = export_model(small_model(method), tmp_path / "policy.onnx", method=method)
    script = EXAMPLES / "robot_control_loop.py"
    argv = [str(script), "--onnx", str(onnx_path), "--max-steps", "15", "--seed", "1"]
    done = subprocess.run(
        [sys.executable, "-c", NO_TORCH, *argv], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    line = done.stdout.strip().splitlines()[-1]
    assert line.startswith("person ") and " steps " in line and "ms per step" in line
    steps = int(line.split(" after ")[1].split(" steps")[0])
    assert 1 <= steps <= 15
    assert ("goal" in line) or steps == 15
