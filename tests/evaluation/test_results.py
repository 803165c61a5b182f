"""The results file: schema of SPEC section 5, the markdown table and the paper comparison."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deepmotion.data.scene import Scene
from deepmotion.data.split import split_people
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.baselines import baseline_method
from deepmotion.evaluation.results import (
    PAPER_TABLE,
    build_results,
    format_markdown,
    load_results,
    validate_results,
    write_episodes,
    write_results,
)
from deepmotion.evaluation.runner import evaluate


@pytest.fixture(scope="module")
def results(synthetic_scene: Scene) -> dict:
    split = split_people([synthetic_scene], seed=0)
    methods = {}
    for key in ("human_replay", "straight_line", "sfm"):
        ev = evaluate(
            baseline_method(key, train_speed_mps=1.3), [synthetic_scene], split, n_resamples=200
        )
        methods[key] = ev.summary
    return build_results(methods, config={"seed": 0}, split=split.to_json())


@pytest.mark.slow
def test_results_json_has_the_spec_schema(results: dict, tmp_path: Path) -> None:
    js, md = write_results(tmp_path / "out", results, paper=True)
    assert "| `human_replay` | 0.0 [0.0, 0.0] | 0.0 [0.0, 0.0] |" in md.read_text()
    obj = json.loads(js.read_text())
    assert set(obj) == {"methods", "config", "split"}
    # Rows come in table order: references last.
    assert list(obj["methods"]) == ["sfm", "straight_line", "human_replay"]
    for entry in obj["methods"].values():
        for key in ("spd", "dtw", "proximity", "collisions", "wall_collisions", "target", "n"):
            assert key in entry
        assert 0.0 <= entry["target"] <= 1.0
        assert isinstance(entry["n"], int) and entry["n"] == len(obj["split"]["test"])
        for metric, (low, high) in entry["ci95"].items():
            assert low <= entry[metric] + 1e-12 and entry[metric] <= high + 1e-12, metric
    assert obj["methods"]["human_replay"]["spd"] == 0.0
    assert load_results(js) == obj
    assert not list((tmp_path / "out").glob(".*tmp"))  # atomic: no temp files left


def test_markdown_has_the_table_and_the_paper_ratios(results: dict) -> None:
    text = format_markdown(results, title="T", paper=True)
    assert "| `sfm` |" in text and "Table I" in text
    # Paper's SFM / LSTM SPD ratio 3817 / 151 appears in the comparison table.
    assert f"{PAPER_TABLE['sfm']['spd'] / PAPER_TABLE['deepmotion_lstm']['spd']:.3g}" in text
    # Our straight_line row relative to itself is 1.00 in the floors table.
    assert "| `straight_line` | 1 | 1 |" in text


def test_invalid_results_are_clear_errors(results: dict) -> None:
    with pytest.raises(DeepMotionError, match="methods, config and split"):
        validate_results({"methods": {}})
    bad = json.loads(json.dumps(results))
    bad["methods"]["sfm"]["target"] = 95.0
    with pytest.raises(DeepMotionError, match="fraction"):
        validate_results(bad)
    del bad["methods"]["sfm"]["dtw"]
    with pytest.raises(DeepMotionError, match="lacks dtw"):
        validate_results(bad)


def test_close_collisions_are_summarised_and_listed(synthetic_scene: Scene, tmp_path: Path) -> None:
    split = split_people([synthetic_scene], seed=0)
    ev = evaluate(baseline_method("human_replay"), [synthetic_scene], split, n_resamples=200)
    close = [r.close_contacts for r in ev.records]
    assert ev.summary["collisions_close"] == pytest.approx(sum(close) / len(close))
    low, high = ev.summary["ci95"]["collisions_close"]
    assert low <= ev.summary["collisions_close"] <= high
    # Closer than the body contact: never more steps in contact, and here strictly fewer events.
    assert ev.summary["collisions_close"] < ev.summary["collisions"]
    results = build_results({"human_replay": ev.summary}, config={}, split=split.to_json())
    _, md = write_results(tmp_path, results)
    assert "Collisions (0.2 m)" in md.read_text()
    path = write_episodes(tmp_path, {"human_replay": ev.records})
    rows = json.loads(path.read_text())["human_replay"]
    assert [row["collisions_close"] for row in rows] == close
