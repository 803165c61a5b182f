"""``deepmotion bench training``: the epoch it times is the trainer's first epoch (same metrics
row as ``train_run``), and the command writes its figures (speed is measured, never asserted)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deepmotion.benchmarks.training import PARTS, bench_training
from deepmotion.cli.main import main
from deepmotion.training.train import TrainConfig, train_run


@pytest.mark.parametrize("method", ["deepmotion_lstm", "emp"])
@pytest.mark.slow
def test_the_timed_epoch_is_the_trainers_first_epoch(
    synthetic_scene, tmp_path: Path, method: str
) -> None:
    result = bench_training([synthetic_scene], method=method, repeats=2, max_people=6)
    config = TrainConfig(method=method, epochs=1, max_people=6)
    train_run(config, [synthetic_scene], tmp_path / "run", progress=False)
    (row,) = json.loads((tmp_path / "run" / "metrics.json").read_text())["epochs"]
    row.pop("time_s")
    assert result["metrics"] == row
    assert result["same_metrics_every_run"] and len(result["times_s"]) == 2
    assert set(result["parts_s"]) == set(PARTS) == set(result["parts_cpu_s"])
    assert min(result["times_s"]) <= result["epoch_s"] <= max(result["times_s"])
    assert sum(result["parts_s"].values()) > 0 and result["epoch_cpu_s"] > 0


@pytest.mark.slow
def test_bench_training_command(synthetic_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "bench.json"
    argv = ["bench", "training", "--data", str(synthetic_dir), "--methods", "deepmotion_conv"]
    argv += ["--repeats", "1", "--max-people", "4", "--out", str(out)]
    assert main(argv) == 0
    (result,) = json.loads(out.read_text())["training"]
    assert result["benchmark"] == "training" and result["method"] == "deepmotion_conv"
    assert result["repeats"] == 1 and result["threads"] == 1 and result["seed"] == 0
    assert result["samples"]["train_steps"] > 0 and result["minor_page_faults"] >= 0
    assert {"train_loss", "test_direction_acc_10deg"} <= set(result["metrics"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("deepmotion_conv") and "median of 1" in lines[0]
    assert set(json.loads(lines[-1])["epoch_s"]) == {"deepmotion_conv"}


@pytest.mark.parametrize("flags", [["--repeats", "0"], ["--threads", "0"], ["--max-people", "1"]])
def test_bench_training_refuses_nonsense(synthetic_dir: Path, capsys, flags: list[str]) -> None:
    assert main(["bench", "training", "--data", str(synthetic_dir), *flags]) == 1
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("deepmotion: error: ")
