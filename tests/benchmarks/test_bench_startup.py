"""``deepmotion bench startup``: fresh processes of the command line, timed (the figures
themselves are the benchmark's to report, not asserted here)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import deepmotion
from deepmotion.benchmarks.startup import bench_startup
from deepmotion.cli.main import main
from deepmotion.errors import DeepMotionError

SRC = Path(deepmotion.__file__).resolve().parents[1]


@pytest.mark.slow
def test_bench_startup_times_each_command_in_fresh_processes() -> None:
    results = bench_startup([["data", "--help"], ["export", "--help"]], runs=2, src=SRC)
    assert [r["command"] for r in results] == ["deepmotion data --help", "deepmotion export --help"]
    for r in results:
        assert r["runs"] == 2 and len(r["times_s"]) == 2
        assert r["min_s"] <= r["median_s"] <= r["max_s"] and r["min_s"] > 0


@pytest.mark.slow
def test_a_failing_command_or_a_wrong_src_is_one_error(tmp_path: Path) -> None:
    with pytest.raises(DeepMotionError, match="exited with 2"):
        bench_startup([["data", "--no-such-option"]], runs=1, src=SRC)
    with pytest.raises(DeepMotionError, match="src folder"):
        bench_startup(runs=1, src=tmp_path)


@pytest.mark.slow
def test_bench_startup_command_writes_json(tmp_path: Path, capsys) -> None:
    out = tmp_path / "startup.json"
    argv = ["bench", "startup", "--runs", "1", "--command", "data --help", "--out", str(out)]
    assert main([*argv, "--src", str(SRC)]) == 0
    printed = capsys.readouterr().out
    assert "deepmotion data --help" in printed and "median" in printed
    (row,) = json.loads(out.read_text())["startup"]
    assert row["command"] == "deepmotion data --help" and row["src"] == str(SRC)
