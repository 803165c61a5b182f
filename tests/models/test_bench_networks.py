"""``deepmotion bench networks`` writes its figures (speed is measured, never asserted)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deepmotion.cli.main import main


@pytest.mark.slow
def test_bench_networks_command(tmp_path: Path, capsys) -> None:
    out = tmp_path / "bench.json"
    assert (
        main(
            [
                "bench",
                "networks",
                "--methods",
                "emp",
                "--repeats",
                "1",
                "--steps",
                "5",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    (result,) = json.loads(out.read_text())["networks"]
    assert result["method"] == "emp" and result["threads"] == 1
    assert result["policy_latency_s"] > 0 and result["throughput_steps_per_s"] > 0
    assert result["parameters"] > 0 and result["plain_forward_top_ops"]
    assert "detour_policy_latency_s" not in result  # emp never detours
    assert "emp" in capsys.readouterr().out


@pytest.mark.slow
def test_bench_networks_times_a_trained_checkpoint(tmp_path: Path, capsys) -> None:
    import torch

    from deepmotion.models.checkpoint import save_checkpoint
    from deepmotion.models.registry import build_model
    from tests.models.tiny import TINY

    torch.manual_seed(0)
    model = build_model("deepmotion_plus", TINY["deepmotion_plus"]).eval()
    path = save_checkpoint(tmp_path / "best.pt", model, TINY["deepmotion_plus"])
    out = tmp_path / "bench.json"
    argv = ["bench", "networks", "--checkpoint", str(path), "--repeats", "1", "--steps", "3"]
    assert main([*argv, "--out", str(out)]) == 0
    (result,) = json.loads(out.read_text())["networks"]  # only the checkpoint: no fresh rows
    assert result["method"] == "deepmotion_plus" and result["checkpoint"] == str(path)
    assert result["parameters"] == sum(p.numel() for p in model.parameters())
    # deepmotion_plus is also timed behind its detour, which costs time on top
    assert result["detour_policy_latency_s"] > 0 and result["detour_policy_cpu_s_per_step"] > 0
    printed = capsys.readouterr().out
    assert "deepmotion_plus (trained)" in printed and "with its detour" in printed
