"""``deepmotion decide``: every combination of the grid evaluated on the validation scenes, the
rule's choice (and its fallback), the record written, a test scene refused."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from deepmotion.cli.main import main
from deepmotion.data.scene import load_scene
from deepmotion.data.split import Split
from deepmotion.errors import DeepMotionError
from deepmotion.models.checkpoint import save_checkpoint
from deepmotion.models.registry import build_model
from deepmotion.pipeline.decide import DecisionRule, candidates
from tests.models.tiny import TINY


def test_candidates_are_every_combination_with_the_fixed_settings() -> None:
    got = candidates({"follow_pace": [True, False], "goal_cone_deg": [None, 90]}, {"x": 1})
    assert len(got) == 4 and all(c["x"] == 1 for c in got)
    assert {(c["follow_pace"], c["goal_cone_deg"]) for c in got} == {
        (True, None), (True, 90), (False, None), (False, 90)
    }  # fmt: skip
    with pytest.raises(DeepMotionError, match="both"):
        candidates({"x": [1]}, {"x": 2})


def test_the_rule_checks_pace_goals_and_contacts() -> None:
    rule = DecisionRule()
    good = {"pace": 1.0, "goals": 1.0, "contacts_close": 0.1}
    assert rule.passes(good, people_contacts=0.05)
    assert not rule.passes({**good, "pace": 0.8}, 0.05)
    assert not rule.passes({**good, "goals": 0.98}, 0.05)
    assert not rule.passes({**good, "contacts_close": 0.11}, 0.05)
    # where the people touch nobody, the floor: 0.02 per episode
    assert rule.contact_limit(0.0) == 0.02
    assert not rule.passes({**good, "contacts_close": 0.03}, 0.0)


def _checkpoint(tmp_path: Path, split: Split | None) -> Path:
    torch.manual_seed(0)
    config = TINY["deepmotion_plus"]
    model = build_model("deepmotion_plus", config).eval()
    with torch.no_grad():  # a heading that reads the scan, at a walking speed
        torch.nn.init.normal_(model.direction_head.weight, std=1.0)
        model.speed_head.bias.fill_(1.0)
    return save_checkpoint(tmp_path / "plus.pt", model, config, split=split)


@pytest.mark.slow
def test_decide_evaluates_every_candidate_and_records_the_choice(
    synthetic_dir: Path, tmp_path: Path, capsys
) -> None:
    path = _checkpoint(tmp_path, None)
    out = tmp_path / "choice.json"
    argv = ["decide", "--checkpoint", str(path), "--data", str(synthetic_dir)]
    argv += ["--grid", "safety_weight=0,3", "--grid", "goal_cone_deg=none,30"]
    argv += ["--plus-setting", "follow_pace=true", "--test-people", "6", "--out", str(out)]
    assert main(argv) == 0
    record = json.loads(out.read_text())
    rows = record["candidates"]
    assert len(rows) == 4 and all(r["settings"]["follow_pace"] is True for r in rows)
    assert all(r["n"] == 6 for r in rows)
    # a 30 degree cone round the goal changes the paths of a network that reads its scan
    assert len({round(r["dtw"], 9) for r in rows}) > 1
    passing = [r for r in rows if r["passes"]]
    chosen = min(passing or rows, key=lambda r: r["dtw"])
    assert record["chosen"] == chosen["settings"]
    assert record["chosen_by"] == ("rule" if passing else
                                   "lowest mean DTW (no candidate passes the rule)")  # fmt: skip
    printed = capsys.readouterr().out
    assert "--plus-setting follow_pace=true" in printed.splitlines()[-1]


def test_decide_refuses_a_scene_with_the_checkpoints_test_people(
    synthetic_dir: Path, tmp_path: Path, capsys
) -> None:
    scene = load_scene(synthetic_dir)
    ids = sorted(scene.usable_people)
    split = Split(seed=0, train_fraction=0.5, train=tuple((scene.name, i) for i in ids[:3]),
                  test=tuple((scene.name, i) for i in ids[3:6]))  # fmt: skip
    path = _checkpoint(tmp_path, split)
    argv = ["decide", "--checkpoint", str(path), "--data", str(synthetic_dir)]
    argv += ["--grid", "safety_weight=0,3", "--out", str(tmp_path / "c.json")]
    assert main(argv) == 1
    assert "holds test people" in capsys.readouterr().err
    assert not (tmp_path / "c.json").exists()


def test_decide_refuses_a_grid_of_a_setting_that_needs_training(
    synthetic_dir: Path, tmp_path: Path, capsys
) -> None:
    path = _checkpoint(tmp_path, None)
    argv = ["decide", "--checkpoint", str(path), "--data", str(synthetic_dir)]
    assert main([*argv, "--grid", "trunk_channels=4,8", "--out", str(tmp_path / "c.json")]) == 1
    assert "trunk_channels" in capsys.readouterr().err
    assert main([*argv, "--grid", "safety_weight", "--out", str(tmp_path / "c.json")]) == 1
    assert "NAME=V1,V2" in capsys.readouterr().err
