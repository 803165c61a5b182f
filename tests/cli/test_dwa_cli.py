"""``dwa`` through the commands: ``evaluate --method dwa`` and ``render --method dwa``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deepmotion.cli.main import main
from deepmotion.data.scene import Scene
from deepmotion.evaluation.results import load_results


@pytest.mark.slow
def test_evaluate_and_render_dwa(
    synthetic_dir: Path, synthetic_scene: Scene, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "eval"
    argv = ["evaluate", "--method", "dwa", "--data", str(synthetic_dir), "--out", str(out)]
    assert main([*argv, "--no-figures", "--max-steps", "40"]) == 0
    entry = load_results(out / "results.json")["methods"]["dwa"]
    assert entry["n"] > 0 and 0.0 <= entry["target"] <= 1.0
    # Paired with the straight line run on the same people, and the interaction subset.
    assert entry["vs_straight_line"]["n"] == entry["n"]
    low, high = entry["vs_straight_line"]["ci95"]["dtw"]
    assert low <= entry["vs_straight_line"]["dtw"] <= high
    episodes = json.loads((out / "episodes.json").read_text())["dwa"]
    assert entry["interaction"]["n"] == sum(e["interaction"] for e in episodes) > 0
    text = (out / "results.md").read_text()
    assert "DTW - straight_line" in text and "Interaction subset" in text
    gif = tmp_path / "dwa.gif"
    person = str(synthetic_scene.usable_people[0])
    argv = ["render", "--method", "dwa", "--data", str(synthetic_dir), "--person", person]
    assert main([*argv, "--out", str(gif), "--max-steps", "5"]) == 0
    assert "dwa on" in capsys.readouterr().out and gif.stat().st_size > 0
