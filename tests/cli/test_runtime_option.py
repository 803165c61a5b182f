"""``--runtime onnx`` on ``evaluate`` and ``bench networks``: the checkpoint's network run by
ONNX Runtime drives as PyTorch's does (results.json records the runtime; the default writes
what it wrote before); without ONNX Runtime, one line and nothing written."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import torch

from deepmotion.cli.main import main
from deepmotion.models.checkpoint import save_checkpoint
from deepmotion.models.registry import build_model
from tests.models.tiny import TINY

PLUS = "deepmotion_plus"


@pytest.fixture(scope="module")
def plus_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch.manual_seed(0)
    model = build_model(PLUS, TINY[PLUS]).eval()
    with torch.no_grad():  # a direction head that is not zero: the headings vary
        model.direction_head.weight.normal_(0.0, 0.5)
    return save_checkpoint(tmp_path_factory.mktemp("plus") / "best.pt", model, TINY[PLUS])


def _evaluate(checkpoint: Path, data: Path, out: Path, *extra: str) -> dict:
    argv = ["evaluate", "--checkpoint", str(checkpoint), "--data", str(data), "--out", str(out)]
    argv += ["--split", "all", "--test-people", "4", "--max-steps", "40", "--no-figures", *extra]
    assert main(argv) == 0
    return json.loads((out / "results.json").read_text())


@pytest.mark.slow
def test_evaluate_with_the_onnx_runtime_drives_as_torch(
    plus_checkpoint: Path, synthetic_dir: Path, tmp_path: Path
) -> None:
    pytest.importorskip("onnxruntime")
    torch_run = _evaluate(plus_checkpoint, synthetic_dir, tmp_path / "torch")
    onnx_run = _evaluate(plus_checkpoint, synthetic_dir, tmp_path / "onnx", "--runtime", "onnx")
    assert "runtime" not in torch_run["config"]  # the default's results as before
    assert onnx_run["config"]["runtime"] == "onnx"
    assert onnx_run["config"]["test_people"] == torch_run["config"]["test_people"]
    for key in ("dtw", "spd", "target"):
        want = torch_run["methods"][PLUS][key]
        assert onnx_run["methods"][PLUS][key] == pytest.approx(want, rel=1e-4, abs=1e-6)
    episodes = [json.loads((tmp_path / r / "episodes.json").read_text()) for r in ("torch", "onnx")]
    steps = [[e["steps"] for e in run[PLUS]] for run in episodes]
    assert steps[0] == steps[1]


def test_the_onnx_runtime_without_onnxruntime_is_one_line(
    plus_checkpoint: Path, synthetic_dir: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # import onnxruntime -> ImportError
    out = tmp_path / "never"
    argv = ["evaluate", "--checkpoint", str(plus_checkpoint), "--data", str(synthetic_dir)]
    assert main([*argv, "--split", "all", "--runtime", "onnx", "--out", str(out)]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'deepmotion[onnx]'" in err[0], err
    assert not out.exists()


def test_an_unknown_runtime_is_a_usage_error(plus_checkpoint: Path, capsys) -> None:
    with pytest.raises(SystemExit):
        main(["bench", "networks", "--checkpoint", str(plus_checkpoint), "--runtime", "tvm"])
    assert "invalid choice: 'tvm'" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_networks_times_the_onnx_runtime(
    plus_checkpoint: Path, tmp_path: Path, capsys
) -> None:
    pytest.importorskip("onnxruntime")
    out = tmp_path / "bench.json"
    argv = ["bench", "networks", "--checkpoint", str(plus_checkpoint), "--repeats", "1"]
    assert main([*argv, "--steps", "3", "--runtime", "onnx", "--out", str(out)]) == 0
    (result,) = json.loads(out.read_text())["networks"]
    assert result["runtime"] == "onnx" and result["method"] == PLUS
    assert result["policy_latency_s"] > 0 and result["detour_policy_cpu_s_per_step"] > 0
    assert "runtime onnx" in capsys.readouterr().out
