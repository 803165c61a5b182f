"""``evaluate`` with several rows at once: checkpoints, ONNX files, a policy class of the
user's (from a file outside the package) and baselines, all on the same people, in one table
with the paired differences and one report; ``--test-people``; a checkpoint without ``--data``
finds its own scenes; ``--lidar-range`` names the learned rows ``METHOD@6m``."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from deepmotion.cli.main import main
from deepmotion.data.scene import Scene, load_scene
from deepmotion.data.split import Split, split_people
from deepmotion.models.checkpoint import load_checkpoint, save_checkpoint
from deepmotion.training.train import TrainConfig, train_run
from tests.export.test_onnx import small_model
from tests.models.tiny import TINY

STEPS = ["--max-steps", "30", "--no-figures"]

PLANNER = '''
import numpy as np

from deepmotion.simulator.policy import Action


class GoalSeeker:
    """Walks straight at its goal at 1 m/s: a planner written outside the package."""

    name = "goal_seeker"

    def reset(self, n_episodes):
        self.n_episodes = n_episodes

    def act(self, observation):
        offset = observation.goal_xy_m - observation.robot_xy_m
        heading_deg = np.degrees(np.arctan2(offset[:, 1], offset[:, 0])) % 360
        return Action(heading_deg=heading_deg, speed_mps=np.where(observation.active, 1.0, 0.0))


class NoAct:
    name = "no_act"

    def reset(self, n_episodes):
        pass


class Fussy:
    def __init__(self, weights):
        self.weights = weights


NOT_A_CLASS = 3
'''


@pytest.fixture(scope="module")
def checkpoint(synthetic_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny grp trained for one epoch on the synthetic scene (it records its scenes)."""
    scene = load_scene(synthetic_dir)
    config = TrainConfig(method="grp", epochs=1, max_people=8, seed=0)
    out = tmp_path_factory.mktemp("trained") / "grp"
    return train_run(config, [scene], out, model_config=TINY["grp"], progress=False)


@pytest.fixture(scope="module")
def planner(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("mine") / "my_planner.py"
    path.write_text(PLANNER)
    return path


def _episodes(out: Path) -> dict[str, list[tuple[str, int]]]:
    rows = json.loads((out / "episodes.json").read_text())
    return {key: [(e["scene"], e["person_id"]) for e in eps] for key, eps in rows.items()}


def _one_error(capsys: pytest.CaptureFixture) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("deepmotion: error: "), err
    return err[0]


def test_one_command_tables_a_checkpoint_an_onnx_file_a_policy_and_baselines(
    checkpoint: Path, planner: Path, synthetic_dir: Path, tmp_path: Path, capsys
) -> None:
    pytest.importorskip("onnxruntime")
    onnx_path = tmp_path / "grp.onnx"
    assert main(["export", "--checkpoint", str(checkpoint), "--onnx", str(onnx_path)]) == 0
    out = tmp_path / "compare"
    argv = ["evaluate", "--checkpoint", str(checkpoint), "--onnx", str(onnx_path)]
    argv += ["--policy", f"{planner}:GoalSeeker", "--method", "sfm", "dwa", "straight_line"]
    argv += ["--data", str(synthetic_dir), "--out", str(out), *STEPS]
    capsys.readouterr()
    assert main(argv) == 0
    results = json.loads((out / "results.json").read_text())
    rows = {"grp", "grp@onnx", "goal_seeker", "sfm", "dwa", "straight_line"}
    assert set(results["methods"]) == rows
    # Every row on the same episodes: the checkpoint's test people.
    episodes = _episodes(out)
    assert set(episodes) == rows
    _, meta = load_checkpoint(checkpoint)
    test = sorted(meta.split.test)
    assert all(sorted(keys) == test for keys in episodes.values())
    for entry in results["methods"].values():
        assert entry["n"] == len(test)
        paired = entry["vs_straight_line"]
        assert paired["n"] == len(test) and set(paired["ci95"]) == {"dtw", "spd"}
    assert results["methods"]["straight_line"]["vs_straight_line"]["dtw"] == 0.0
    # The exported network drives as its checkpoint does.
    assert results["methods"]["grp@onnx"]["dtw"] == pytest.approx(
        results["methods"]["grp"]["dtw"], rel=1e-4
    )
    assert results["config"]["rows"]["goal_seeker"] == {
        "kind": "policy",
        "source": f"{planner}:GoalSeeker",
    }
    assert results["config"]["checkpoint"] == str(checkpoint)
    report = (out / "report.html").read_text()
    assert all(f'"{key}"' in report for key in rows)
    markdown = (out / "results.md").read_text()
    assert "Against the straight-line floor" in markdown
    assert all(f"`{key}`" in markdown for key in rows)
    printed = capsys.readouterr().out
    assert all(f"| `{key}` |" in printed for key in rows)


def test_two_checkpoints_of_one_method_are_two_rows(
    checkpoint: Path, synthetic_dir: Path, tmp_path: Path
) -> None:
    for run in ("run_a", "run_b"):
        (tmp_path / run).mkdir()
        shutil.copy(checkpoint, tmp_path / run / "best.pt")
    out = tmp_path / "two"
    argv = ["evaluate", "--checkpoint", str(tmp_path / "run_a" / "best.pt")]
    argv += [str(tmp_path / "run_b" / "best.pt"), "--data", str(synthetic_dir)]
    assert main([*argv, "--out", str(out), *STEPS]) == 0
    methods = json.loads((out / "results.json").read_text())["methods"]
    assert set(methods) == {"grp@run_a", "grp@run_b"}
    assert methods["grp@run_a"]["dtw"] == methods["grp@run_b"]["dtw"]  # the same weights


def test_the_same_file_twice_is_one_error(
    checkpoint: Path, synthetic_dir: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "twice"
    argv = ["evaluate", "--checkpoint", str(checkpoint), str(checkpoint)]
    assert main([*argv, "--data", str(synthetic_dir), "--out", str(out)]) == 1
    assert "given twice" in _one_error(capsys)
    assert not out.exists()


@pytest.mark.parametrize(
    ("spec", "says"),
    [
        ("no_colon_here", "package.module:Class or path/to/file.py:Class"),
        ("{dir}/missing.py:GoalSeeker", "no such Python file"),
        ("no_such_module_xyz:Planner", "no module named 'no_such_module_xyz'"),
        ("{planner}:Nope", "has no 'Nope'"),
        ("{planner}:NOT_A_CLASS", "expected a class"),
        ("{planner}:NoAct", "without act(observation) -> Action"),
        ("{planner}:Fussy", "Fussy() failed (TypeError"),
        ("{broken}:Planner", "importing the file failed (SyntaxError"),
    ],
)
def test_a_bad_policy_spec_is_one_line(
    spec: str, says: str, planner: Path, synthetic_dir: Path, tmp_path: Path, capsys
) -> None:
    broken = tmp_path / "broken.py"
    broken.write_text("class Planner(:\n")
    spec = spec.format(dir=tmp_path, planner=planner, broken=broken)
    out = tmp_path / "out"
    argv = ["evaluate", "--policy", spec, "--method", "sfm", "--data", str(synthetic_dir)]
    assert main([*argv, "--out", str(out)]) == 1
    assert says in _one_error(capsys)
    assert not out.exists()


def test_test_people_keeps_that_many_seeded_as_reproduce_does(
    synthetic_dir: Path, synthetic_scene: Scene, tmp_path: Path
) -> None:
    out = tmp_path / "four"
    argv = ["evaluate", "--method", "straight_line", "sfm", "--test-people", "4", "--seed", "3"]
    assert main([*argv, "--data", str(synthetic_dir), "--out", str(out), *STEPS]) == 0
    expected = split_people([synthetic_scene], seed=3).test_subset(4, 3)
    assert sum(len(ids) for ids in expected.values()) == 4
    wanted = sorted((name, p) for name, ids in expected.items() for p in ids)
    for keys in _episodes(out).values():
        assert sorted(keys) == wanted
    config = json.loads((out / "results.json").read_text())["config"]
    assert config["max_test_people"] == 4 and config["test_people"] == expected


def test_a_checkpoint_without_data_is_evaluated_on_its_own_split(
    checkpoint: Path, tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("DEEPMOTION_DATA", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "no_cache"))
    out = tmp_path / "own"
    capsys.readouterr()
    assert main(["evaluate", "--checkpoint", str(checkpoint), "--out", str(out), *STEPS]) == 0
    printed = capsys.readouterr().out
    assert "split: synthetic" in printed and "the checkpoint's record" in printed
    _, meta = load_checkpoint(checkpoint)
    assert sorted(_episodes(out)["grp"]) == sorted(meta.split.test)


def test_a_reproduce_run_folder_says_where_its_scenes_are(
    synthetic_dir: Path, synthetic_scene: Scene, tmp_path: Path, capsys, monkeypatch
) -> None:
    """A checkpoint that records no scenes (one written before they were recorded), in a
    reproduce folder OUT/runs/METHOD/best.pt: OUT/results.json's config.data has them."""
    monkeypatch.delenv("DEEPMOTION_DATA", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "no_cache"))
    split = split_people([synthetic_scene], seed=0)
    run = tmp_path / "repro" / "runs" / "grp"
    run.mkdir(parents=True)
    ckpt = save_checkpoint(run / "best.pt", small_model("grp"), TINY["grp"], split=split)
    (tmp_path / "repro" / "results.json").write_text(
        json.dumps({"config": {"data": [str(synthetic_dir)]}})
    )
    out = tmp_path / "ev"
    assert main(["evaluate", "--checkpoint", str(ckpt), "--out", str(out), *STEPS]) == 0
    assert "results.json" in capsys.readouterr().out
    assert sorted(_episodes(out)["grp"]) == sorted(split.test)
    # Nowhere to be found: one line saying what to pass.
    lost = save_checkpoint(tmp_path / "lost.pt", small_model("grp"), TINY["grp"], split=split)
    assert main(["evaluate", "--checkpoint", str(lost), "--out", str(tmp_path / "x")]) == 1
    err = _one_error(capsys)
    assert "synthetic" in err and "pass --data" in err
    assert not (tmp_path / "x").exists()


def test_a_shorter_lidar_names_the_learned_rows_as_reproduce_does(
    checkpoint: Path, planner: Path, synthetic_dir: Path, tmp_path: Path
) -> None:
    out = tmp_path / "short"
    argv = ["evaluate", "--checkpoint", str(checkpoint), "--policy", f"{planner}:GoalSeeker"]
    argv += ["--method", "sfm", "--lidar-range", "6", "--data", str(synthetic_dir)]
    assert main([*argv, "--out", str(out), *STEPS]) == 0
    methods = json.loads((out / "results.json").read_text())["methods"]
    assert set(methods) == {"grp@6m", "goal_seeker@6m", "sfm"}
    assert methods["grp@6m"]["lidar_range_m"] == 6.0 and "lidar_range_m" not in methods["sfm"]


def test_a_second_checkpoint_trained_on_the_test_people_is_refused(
    checkpoint: Path, synthetic_dir: Path, synthetic_scene: Scene, tmp_path: Path, capsys
) -> None:
    _, meta = load_checkpoint(checkpoint)
    swapped = Split(seed=0, train_fraction=0.5, train=meta.split.test, test=meta.split.train)
    other = save_checkpoint(tmp_path / "other.pt", small_model("grp"), TINY["grp"], split=swapped)
    out = tmp_path / "leak"
    argv = ["evaluate", "--checkpoint", str(checkpoint), str(other)]
    assert main([*argv, "--data", str(synthetic_dir), "--out", str(out)]) == 1
    err = _one_error(capsys)
    assert "other.pt" in err and "trained or validated on" in err
    assert not out.exists()


def test_render_animates_a_policy_of_ones_own(
    planner: Path, synthetic_dir: Path, synthetic_scene: Scene, tmp_path: Path, capsys
) -> None:
    gif = tmp_path / "mine.gif"
    person = synthetic_scene.usable_people[0]
    argv = ["render", "--policy", f"{planner}:GoalSeeker", "--data", str(synthetic_dir)]
    argv += ["--person", str(person), "--max-steps", "5", "--out", str(gif)]
    assert main(argv) == 0
    assert f"goal_seeker on synthetic person {person}" in capsys.readouterr().out
    assert gif.stat().st_size > 0
