"""``deepmotion reproduce --train-data ... --test-data ...`` and ``--leave-one-out`` on two
tiny synthetic scenes (one EWAP folder with a map, one four-column file without), with quick
settings and one network: the right people on each side, the scenes recorded in results.json,
a table per fold and the mean over folds."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from deepmotion.cli.main import main
from deepmotion.data.scene import load_scene
from deepmotion.data.synthetic import SyntheticSceneConfig, write_synthetic_scene
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.results import load_results
from deepmotion.pipeline.reproduce import ReproduceConfig
from tests.helpers import without_timings, write_four_column

ROWS = ["emp", "emp@blind", "dwa", "sfm", "straight_line", "straight_line_oracle", "human_replay"]
QUICK = ["--quick", "--networks", "emp", "--test-people", "3", "--max-steps", "10"]


@pytest.fixture(scope="module")
def two_scenes(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """``a``: a synthetic corridor (EWAP, with its map); ``b``: another one (other seed) as a
    four-column file, so without a map."""
    root = tmp_path_factory.mktemp("scenes")
    config = SyntheticSceneConfig(n_people=14, duration_s=40.0)
    a = write_synthetic_scene(root / "a", seed=1, config=config)
    other = load_scene(write_synthetic_scene(root / "other", seed=2, config=config))
    rows = sorted(
        (int(f), pid, float(x), float(y))
        for pid, t in other.tracks.items()
        for f, (x, y) in zip(t.frames, t.xy_m, strict=True)
    )
    return a, write_four_column(root / "b.txt", rows)


def _keys(path: Path) -> list[list]:
    scene = load_scene(path)
    return [[scene.name, p] for p in scene.usable_people]


@pytest.mark.slow
def test_train_on_one_scene_and_test_on_another(
    two_scenes: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    a, b = two_scenes
    out = tmp_path / "cross"
    argv = ["reproduce", "--train-data", str(a), "--test-data", str(b), "--out", str(out)]
    assert main([*argv, *QUICK, "--no-progress"]) == 0
    assert "| `emp` |" in capsys.readouterr().out
    results = load_results(out / "results.json")
    assert list(results["methods"]) == ROWS
    config = results["config"]
    assert config["protocol"] == {
        "name": "cross_scene",
        "train_scenes": ["a"],
        "test_scenes": ["b"],
        "roles": {"a": "train", "b": "test"},
    }
    assert config["data"] == {"train_data": [str(a)], "test_data": [str(b)]}
    assert config["reproduce"]["networks"] == ["emp"]
    # Every usable person of a is trained on, every usable person of b tested on.
    split = json.loads((out / "split.json").read_text())
    assert split["train"] == _keys(a) and split["test"] == _keys(b)
    assert json.loads((out / "runs" / "emp" / "split.json").read_text()) == split
    # straight_line walks at the training people's mean speed.
    speed = load_scene(a).mean_speed_mps()
    assert config["straight_line_speed_mps"] == pytest.approx(speed)
    # Every row ran on the same 3 people of b (the --test-people subset), and only of b.
    episodes = json.loads((out / "episodes.json").read_text())
    people = {key: [(e["scene"], e["person_id"]) for e in rows] for key, rows in episodes.items()}
    assert all(len(p) == 3 and {s for s, _ in p} == {"b"} for p in people.values())
    assert len({tuple(p) for p in people.values()}) == 1
    assert list(config["test_people"]) == ["b"]
    md = (out / "results.md").read_text()
    assert "trained on a, tested on b" in md and "Table I (ETH" not in md


@pytest.mark.slow
def test_leave_one_scene_out_writes_each_fold_and_the_mean(
    two_scenes: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    a, b = two_scenes
    out = tmp_path / "loo"
    argv = ["reproduce", "--data", str(a), str(b), "--leave-one-out", "--out", str(out)]
    assert main([*argv, *QUICK, "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "fold a (trained on b):" in printed and "fold b (trained on a):" in printed
    assert "mean over folds:" in printed
    results = load_results(out / "results.json")
    protocol = results["config"]["protocol"]
    assert protocol["name"] == "leave_one_out" and protocol["scenes"] == ["a", "b"]
    assert [(f["train_scenes"], f["test_scenes"], f["out"]) for f in protocol["folds"]] == [
        (["b"], ["a"], "folds/a"),
        (["a"], ["b"], "folds/b"),
    ]
    folds = {name: load_results(out / "folds" / name / "results.json") for name in ("a", "b")}
    for name, other in (("a", "b"), ("b", "a")):
        fold = folds[name]
        assert fold["config"]["protocol"] == {
            "name": "cross_scene",
            "train_scenes": [other],
            "test_scenes": [name],
            "roles": {other: "train", name: "test"},
        }
        assert fold["split"]["train"] == _keys(b if name == "a" else a)
        assert fold["split"]["test"] == _keys(a if name == "a" else b)
        assert list(fold["methods"]) == ROWS
        assert (out / "folds" / name / "runs" / "emp" / "best.pt").is_file()
        assert (out / "folds" / name / "figures" / "paths.png").is_file()
    # The mean over folds: each held-out scene counts once.
    assert list(results["methods"]) == ROWS
    for key, entry in results["methods"].items():
        for metric in ("spd", "dtw", "collisions", "target"):
            mean = np.mean([folds[n]["methods"][key][metric] for n in ("a", "b")])
            assert entry[metric] == pytest.approx(mean), (key, metric)
            assert entry["folds"]["a"][metric] == folds["a"]["methods"][key][metric]
            low, high = entry["ci95"][metric]
            assert low <= high
        assert entry["n"] == 6 and entry["n_folds"] == 2
    assert results["methods"]["human_replay"]["ci95"]["dtw"] == [0.0, 0.0]
    assert results["split"]["folds"]["a"]["file"] == "folds/a/split.json"
    # The folds are trained together, before any is evaluated: fold b is still exactly the
    # train-on-a, test-on-b run.
    alone = tmp_path / "alone"
    argv = ["reproduce", "--train-data", str(a), "--test-data", str(b), "--out", str(alone)]
    assert main([*argv, *QUICK, "--no-progress"]) == 0
    assert without_timings(load_results(alone / "results.json")["methods"]) == without_timings(
        folds["b"]["methods"]
    )
    md = (out / "results.md").read_text()
    assert "## Mean over folds" in md and "## Per fold: DTW, target and pace" in md
    assert "## Fold a: tested on a, trained on b" in md and "## Fold b" in md


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--train-data", "A"], "--train-data and --test-data go together"),
        (["--test-data", "B"], "--train-data and --test-data go together"),
        (["--train-data", "A", "--test-data", "A"], "both trained and tested on"),
        (["--train-data", "A", "--test-data", "B", "--data", "A"], "--data is for"),
        (["--train-data", "A", "--test-data", "B", "--leave-one-out"], "--leave-one-out takes"),
        (["--data", "A", "--leave-one-out"], "--leave-one-out needs at least two scenes"),
    ],
)
def test_protocol_flags_that_do_not_go_together_are_one_error(
    two_scenes: tuple[Path, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture,
    extra: list[str],
    words: str,
) -> None:
    a, b = two_scenes
    extra = [str(a) if v == "A" else str(b) if v == "B" else v for v in extra]
    out = tmp_path / "never"
    assert main(["reproduce", *extra, "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err
    assert not out.exists()


def test_networks_must_be_known() -> None:
    with pytest.raises(DeepMotionError, match="networks must be one or more of"):
        ReproduceConfig(networks=("gpt",))
    with pytest.raises(DeepMotionError, match="each once"):
        ReproduceConfig(networks=("emp", "emp"))
    # Any order given, table order kept.
    assert ReproduceConfig(networks=("emp", "grp")).networks == ("grp", "emp")
    with pytest.raises(SystemExit):
        main(["reproduce", "--networks", "gpt", "--out", "x"])
