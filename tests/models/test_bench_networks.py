"""``deepmotion bench networks`` writes its figures (speed is measured, never asserted)."""

from __future__ import annotations

import json
from pathlib import Path

from deepmotion.cli.main import main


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
    assert "emp" in capsys.readouterr().out
