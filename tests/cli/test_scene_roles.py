"""``deepmotion reproduce --scenes scenes.toml [--leave-one-out]`` on tiny synthetic scenes:
training, validation and test scenes on their own sides of every split, the validation
scenes' people (never a test person) used for the trainer's choices, and every scene's role
in results.json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deepmotion.cli.main import main
from deepmotion.data.scene import load_scene
from deepmotion.data.synthetic import SyntheticSceneConfig, write_synthetic_scene
from deepmotion.evaluation.results import load_results

QUICK = ["--quick", "--networks", "emp", "--test-people", "3", "--max-steps", "10"]


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A data folder of four small synthetic corridors: a, b (test), c (train), v (validation)."""
    root = tmp_path_factory.mktemp("roles")
    config = SyntheticSceneConfig(n_people=10, duration_s=30.0)
    for seed, name in enumerate(("a", "b", "c", "v"), start=1):
        write_synthetic_scene(root / "data" / name, seed=seed, config=config)
    (root / "scenes.toml").write_text('train = ["c"]\nvalidation = ["v"]\ntest = ["a", "b"]\n')
    return root


def _keys(path: Path) -> list[list]:
    scene = load_scene(path)
    return [[scene.name, p] for p in scene.usable_people]


@pytest.mark.slow
def test_leave_one_out_with_roles_trains_on_train_scenes_and_validates_on_validation_ones(
    data: Path, tmp_path: Path
) -> None:
    out = tmp_path / "loo"
    argv = ["reproduce", "--data", str(data / "data"), "--scenes", str(data / "scenes.toml")]
    assert main([*argv, "--leave-one-out", "--out", str(out), *QUICK, "--no-progress"]) == 0
    results = load_results(out / "results.json")
    protocol = results["config"]["protocol"]
    assert protocol["scenes"] == ["a", "b"]  # the folds: the test scenes
    assert protocol["train_scenes"] == ["c"] and protocol["validation_scenes"] == ["v"]
    assert protocol["roles_file"] == str(data / "scenes.toml")
    d = data / "data"
    for name, other in (("a", "b"), ("b", "a")):
        split = json.loads((out / "folds" / name / "split.json").read_text())
        assert split["train"] == sorted(_keys(d / other) + _keys(d / "c"))
        assert split["validation"] == _keys(d / "v")
        assert split["test"] == _keys(d / name)
        fold = load_results(out / "folds" / name / "results.json")
        assert fold["config"]["protocol"]["roles"] == {
            other: "train",
            "c": "train",
            "v": "validation",
            name: "test",
        }
        # The network's early stopping watched the validation scene's people, all of them.
        metrics = json.loads((out / "folds" / name / "runs" / "emp" / "metrics.json").read_text())
        assert metrics["samples"]["validation_tracks"] == len(_keys(d / "v"))
        episodes = json.loads((out / "folds" / name / "episodes.json").read_text())
        assert {e["scene"] for rows in episodes.values() for e in rows} == {name}


@pytest.mark.slow
def test_roles_alone_train_validate_and_test_on_their_scenes(data: Path, tmp_path: Path) -> None:
    out = tmp_path / "roles"
    argv = ["reproduce", "--data", str(data / "data"), "--scenes", str(data / "scenes.toml")]
    assert main([*argv, "--out", str(out), *QUICK, "--no-progress"]) == 0
    results = load_results(out / "results.json")
    protocol = results["config"]["protocol"]
    assert protocol["name"] == "cross_scene"
    assert protocol["train_scenes"] == ["c"] and protocol["test_scenes"] == ["a", "b"]
    assert protocol["validation_scenes"] == ["v"]
    split = json.loads((out / "split.json").read_text())
    assert split["validation"] == _keys(data / "data" / "v")
    assert {s for s, _ in split["test"]} == {"a", "b"}


def test_a_scene_the_roles_do_not_name_is_refused_before_anything_runs(
    data: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    roles = tmp_path / "partial.toml"
    roles.write_text('train = ["c"]\ntest = ["a"]\n')
    out = tmp_path / "never"
    argv = ["reproduce", "--data", str(data / "data"), "--scenes", str(roles), "--out", str(out)]
    assert main([*argv, "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "no role for scene(s) b, v" in err and "partial.toml" in err
    assert not out.exists()


@pytest.mark.slow
def test_sweep_leave_one_out_with_roles_folds_over_the_test_scenes(
    data: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "sweep"
    argv = ["sweep", "--methods", "straight_line", "emp", "--seeds", "0", "--quick"]
    argv += ["--data", str(data / "data"), "--scenes", str(data / "scenes.toml")]
    argv += ["--leave-one-out", "--out", str(out), "--test-people", "3", "--max-steps", "10"]
    assert main([*argv, "--jobs", "1", "--no-progress"]) == 0
    sweep = json.loads((out / "sweep.json").read_text())
    cells = sorted(sweep["cells"])
    assert cells == ["emp/seed0/a", "emp/seed0/b", "straight_line/seed0/a", "straight_line/seed0/b"]
    cell = json.loads((out / sweep["cells"]["emp/seed0/a"]).read_text())
    fold = cell["settings"]["fold"]
    assert fold["train"] == ["b", "c"] and fold["test"] == ["a"] and fold["validation"] == ["v"]
    assert {s for s, _ in cell["episodes"]["keys"]} == {"a"}
    # --scenes goes with --leave-one-out in a sweep.
    capsys.readouterr()
    bad = ["sweep", "--methods", "straight_line", "--seeds", "0", "--data", str(data / "data")]
    bad += ["--scenes", str(data / "scenes.toml"), "--out", str(tmp_path / "never")]
    assert main([*bad, "--no-progress"]) == 1
    assert "sweep takes --scenes with --leave-one-out" in capsys.readouterr().err
