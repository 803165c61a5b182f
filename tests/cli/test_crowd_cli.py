"""The reactive crowd through the commands: evaluate --crowd, crowd calibrate / tune, bench
crowd, render --crowd, and the Gymnasium environment's crowd= option."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from deepmotion import load_scene
from deepmotion.cli.main import main
from deepmotion.data.scene import Scene
from deepmotion.evaluation.results import load_results
from deepmotion.report.render import run_recorded_episode
from deepmotion.simulator import SimConfig
from deepmotion.simulator.calibrate import calibrate, tune
from deepmotion.simulator.crowd import CROWD_MODELS, CrowdConfig
from tests.helpers import write_scene


@pytest.mark.slow
def test_evaluate_in_a_reactive_crowd_reports_the_disturbance(
    synthetic_dir: Path, tmp_path: Path, capsys
) -> None:
    for crowd in ("replay", "reactive"):
        out = tmp_path / crowd
        args = ["evaluate", "--method", "sfm", "--data", str(synthetic_dir), "--out", str(out)]
        assert main([*args, "--crowd", crowd, "--no-figures"]) == 0
        results = load_results(out / "results.json")
        entry = results["methods"]["sfm"]
        episodes = json.loads((out / "episodes.json").read_text())["sfm"]
        assert results["config"]["sim"]["crowd"] == crowd
        if crowd == "replay":
            assert entry["disturbance"] is None  # the metric does not exist: null, not 0
            assert all(e["disturbance"] is None for e in episodes)
            assert "crowd_model" not in results["config"]
            assert "costs the people" not in (out / "results.md").read_text()
        else:
            d = entry["disturbance"]
            assert d["n"] == entry["n"] == len(episodes)
            extra = [e["disturbance"]["extra_path_m"] for e in episodes]
            assert d["extra_path_m"] == pytest.approx(np.mean(extra))
            assert results["config"]["crowd_model"]["near_m"] == CrowdConfig().near_m
            md = (out / "results.md").read_text()
            assert "## What the robot costs the people near it" in md and "| `sfm` |" in md
            # The paired straight_line reference ran in the same (reactive) world.
            assert entry["vs_straight_line"]["n"] == entry["n"]


@pytest.mark.slow
def test_evaluate_with_a_people_blind_lidar_records_it(
    synthetic_dir: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "blind"
    args = [
        "evaluate",
        "--method",
        "straight_line",
        "--data",
        str(synthetic_dir),
        "--out",
        str(out),
    ]
    assert main([*args, "--crowd", "reactive", "--people-blind", "--no-figures"]) == 0
    sim = load_results(out / "results.json")["config"]["sim"]
    assert sim["lidar_sees_people"] is False and sim["crowd"] == "reactive"


def test_an_unknown_crowd_mode_is_refused(synthetic_dir: Path, tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit):
        main(
            [
                "evaluate",
                "--method",
                "sfm",
                "--data",
                str(synthetic_dir),
                "--crowd",
                "ghosts",
                "--out",
                str(tmp_path / "o"),
            ]
        )
    assert "invalid choice" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def _parallel_walkers(tmp_path: Path) -> Scene:
    """Two people walking side by side 3 m apart, a third one far away: nothing to avoid."""
    rows = []
    for k in range(16):
        rows += [(10 * k, 1, 0.5 * k, 0.0), (10 * k, 2, 0.5 * k, 3.0)]
        rows += [(10 * k, 3, 30.0, -4.0 + 0.4 * k)]
    return load_scene(write_scene(tmp_path / "walkers", None, np.eye(3), rows))


def test_calibration_of_a_scene_that_needs_no_avoiding_is_close_to_exact(tmp_path: Path) -> None:
    c = calibrate(_parallel_walkers(tmp_path))
    assert c.people == 3
    assert c.reached == 1.0
    assert c.contacts_per_person == 0.0 == c.recorded_contacts_per_person
    # Constant speeds and straight lines: the simulation is the recording but for the start
    # from rest (the annotated velocities are 0: a lag of v0 / kappa = 0.5 m at most) and the
    # goal tolerance; the interactions change nothing here.
    assert c.mean_error_m < 0.5
    assert c.mean_error_m == pytest.approx(c.free_error_m, abs=0.01)
    assert 0.9 < c.time_ratio <= 1.05


def test_crowd_calibrate_and_tune_commands(tmp_path: Path, capsys, monkeypatch) -> None:
    scene_dir = tmp_path / "walkers"
    _parallel_walkers(tmp_path)
    assert main(["crowd", "calibrate", str(scene_dir), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["scenes"][0]["scene"] == "walkers"
    assert printed["crowd"]["forces"]["person_a_mps2"] == CrowdConfig().forces.person_a_mps2
    assert printed["crowd"]["model"] == "social_force"  # the default reactive crowd
    assert main(["crowd", "calibrate", str(scene_dir), "--json", "--crowd", "power_law"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["crowd"]["power_law"]["k_m2"] == CROWD_MODELS["power_law"].power_law.k_m2
    assert main(["crowd", "calibrate", str(scene_dir)]) == 0
    assert "walkers" in capsys.readouterr().out
    # tune: every setting of the grid, best first; a small grid for the test.
    small = {"person_a_mps2": (1.0, 4.0), "sidestep_factor": (1.0,)}
    monkeypatch.setattr("deepmotion.simulator.calibrate.TUNING_GRID", small)
    out = tmp_path / "tune.json"
    assert main(["crowd", "tune", str(scene_dir), "--out", str(out), "--top", "1"]) == 0
    trials = json.loads(out.read_text())["trials"]
    assert len(trials) == 2 and all(t["feasible"] for t in trials)
    assert trials[0]["objective_m"] <= trials[1]["objective_m"]
    assert "best of 2" in capsys.readouterr().out
    ranked = tune([load_scene(scene_dir)], small)
    assert [t.params for t in ranked] == [t["params"] for t in trials]


@pytest.mark.slow
def test_bench_crowd_measures_both_worlds_back_to_back(
    synthetic_dir: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "bench.json"
    args = ["bench", "crowd", "--data", str(synthetic_dir), "--repeats", "1", "--out", str(out)]
    assert main(args) == 0
    r = json.loads(out.read_text())["crowd"]
    assert r["method"] == "sfm" and r["episodes"] > 0
    for mode in ("replay", "reactive"):
        assert r[mode]["episode_steps"] > 0 and r[mode]["episode_steps_per_s"] > 0
    ratio = r["replay"]["episode_steps_per_s"] / r["reactive"]["episode_steps_per_s"]
    assert r["slowdown"] == pytest.approx(ratio)
    assert "x slower than replay" in capsys.readouterr().out


@pytest.mark.slow
def test_render_in_a_reactive_crowd_draws_the_simulated_and_the_recorded_people(
    synthetic_dir: Path, synthetic_scene: Scene, tmp_path: Path, capsys
) -> None:
    from deepmotion.evaluation.baselines import make_baseline

    person = synthetic_scene.usable_people[0]
    config = SimConfig(crowd="reactive", max_steps=30)
    record, snaps = run_recorded_episode(make_baseline("sfm"), synthetic_scene, person, config)
    assert record.disturbance is not None and len(snaps) == record.steps + 1
    assert any(len(s.recorded_xy_m) for s in snaps) and any(len(s.people_xy_m) for s in snaps)
    moved = [s for s in snaps if len(s.people_xy_m) and len(s.people_xy_m) == len(s.recorded_xy_m)]
    assert moved  # simulated and recorded people side by side in the frames
    out = tmp_path / "reactive.gif"
    argv = ["render", "--method", "sfm", "--data", str(synthetic_dir), "--crowd", "reactive"]
    assert main([*argv, "--person", str(person), "--out", str(out), "--max-steps", "12"]) == 0
    printed = capsys.readouterr().out
    assert "people near it walked" in printed and out.stat().st_size > 1000


def test_the_gymnasium_environment_takes_a_crowd(synthetic_scene: Scene) -> None:
    pytest.importorskip("gymnasium")
    from deepmotion.envs import CrowdReplayEnv
    from deepmotion.errors import DeepMotionError

    env = CrowdReplayEnv(synthetic_scene, crowd="reactive", render_mode="rgb_array")
    assert env.config.crowd == "reactive"
    obs, _info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert env.batch.crowd is not None
    for _ in range(5):
        obs, _reward, terminated, truncated, _info = env.step(np.array([0.0, 1.0], np.float32))
        if terminated or truncated:
            break
    assert env.observation_space.contains(obs)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3
    replay = CrowdReplayEnv(synthetic_scene)
    assert replay.config.crowd == "replay" and replay.reset(seed=1)[1]["person_id"] >= 0
    assert replay.batch.crowd is None
    with pytest.raises(DeepMotionError, match="crowd must be one of"):
        CrowdReplayEnv(synthetic_scene, crowd="simulated")
