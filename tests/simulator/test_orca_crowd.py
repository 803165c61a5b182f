"""The ORCA crowd (``crowd="orca"``): the reactive crowd's people, plan and rules, moved by ORCA
through pyrvo (the ``orca`` extra, also in the ``test`` extra)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from deepmotion import DeepMotionError, load_scene
from deepmotion.cli.main import main
from deepmotion.data.scene import Scene
from deepmotion.evaluation.baselines import make_baseline
from deepmotion.evaluation.results import load_results
from deepmotion.evaluation.runner import run_episodes
from deepmotion.simulator import ReplayBatch, SimConfig
from deepmotion.simulator.calibrate import calibrate
from deepmotion.simulator.crowd import CrowdConfig
from deepmotion.simulator.orca_crowd import OrcaConfig, OrcaCrowd, wall_polygons
from tests.helpers import write_scene
from tests.simulator.test_crowd import (
    _corridor,
    _empty_scene,
    _run_crowd,
    _walk,
    standing_robot_path,
)

pytest.importorskip("pyrvo")

ORCA = SimConfig(crowd="orca")
TOUCH_M = CrowdConfig().forces.person_d_m  # 0.4 m: two radii


def _run(scene: Scene, steps: int) -> tuple[OrcaCrowd, np.ndarray]:
    """Everyone moved by ORCA (nobody replaced, no robot); positions (T, Q, 2), NaN when absent."""
    return _run_crowd(scene, steps, kind=OrcaCrowd)


def test_two_people_walking_head_on_pass_each_other_without_contact(tmp_path: Path) -> None:
    # Nearly on one line (0.05 m apart), towards each other at 1.25 m/s.
    rows = _walk(1, (0.0, 5.0), (0.5, 0.0), 21) + _walk(2, (10.0, 5.05), (-0.5, 0.0), 21)
    crowd, xy = _run(_empty_scene(tmp_path, rows), 60)
    gap = np.linalg.norm(xy[:, 0] - xy[:, 1], axis=-1)
    both = np.isfinite(gap)
    assert both.sum() > 10
    assert gap[both].min() > TOUCH_M - 1e-6  # never touched
    assert crowd.reached[0].all()  # both left at their goals, on the far side
    assert np.nanmax(np.abs(xy[..., 1] - 5.0)) > 0.1  # they stepped aside to pass


def test_a_person_walks_to_their_goal_and_leaves(tmp_path: Path) -> None:
    # Person 3 enters at frame 40 (step 4) at (5, 8) and walks 4 m down in 8 steps.
    rows = _walk(1, (0.0, 0.0), (0.5, 0.0), 21) + _walk(3, (5.0, 8.0), (0.0, -0.5), 9, f0=40)
    scene = _empty_scene(tmp_path, rows)
    batch = ReplayBatch(scene, [1], ORCA)
    crowd = batch.crowd
    assert isinstance(crowd, OrcaCrowd)
    assert crowd.plan.enter_step.tolist() == [[4]]
    policy = make_baseline("straight_line_oracle")
    seen = []
    while not batch.done:
        obs = batch.step(policy.act(batch.observation()))
        seen.append(obs.people_present[0].any())
        if batch.t == 4:
            np.testing.assert_allclose(obs.people_xy_m[0][obs.people_present[0]][0], [5.0, 8.0])
    assert not any(seen[:3]) and seen[3]  # absent until step 4
    assert crowd.reached[0, 0] and not seen[-1]  # left at the goal
    assert 8 <= crowd.left_step[0, 0] <= 4 + 9  # about the recorded duration
    goal_m = np.linalg.norm(crowd.xy_m[0, 0] - scene.track(3).goal_xy_m)
    assert goal_m <= CrowdConfig().goal_tolerance_m


def test_a_person_steps_aside_for_a_robot_standing_in_the_way(tmp_path: Path) -> None:
    scene = _corridor(tmp_path)
    polygons = wall_polygons(scene.obstacle_map)
    assert len(polygons) == 2  # each wall one rectangle
    config = SimConfig(max_steps=60, crowd="orca")
    batch = ReplayBatch(scene, [9], config)
    path, record = standing_robot_path(batch)
    assert record.contacts == 0 and record.close_contacts == 0
    assert path[:, 0].max() > 16.0  # past the robot
    assert np.abs(path[:, 1] - 5.0).max() > 0.3  # stepped aside
    assert 3.0 < path[:, 1].min() and path[:, 1].max() < 7.0  # between the walls
    assert batch.crowd.reached[0, 0]
    assert record.disturbance.near_people == 1
    assert record.disturbance.extra_path_m > 0.05 and record.disturbance.delay_s > 0.0


def test_same_episodes_same_result_and_replay_is_unchanged(synthetic_scene: Scene) -> None:
    people = synthetic_scene.usable_people[:6]
    policy = make_baseline("sfm")
    config = dataclasses.replace(ORCA, max_steps=80)
    first = run_episodes(policy, synthetic_scene, people, config)
    second = run_episodes(policy, synthetic_scene, people, config)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a.path_xy_m, b.path_xy_m)
        assert a.contacts == b.contacts and a.disturbance == b.disturbance
    # Replay does not build a crowd, whatever the crowd models are.
    replay = dataclasses.replace(config, crowd="replay")
    assert ReplayBatch(synthetic_scene, people, replay).crowd is None
    again = run_episodes(policy, synthetic_scene, people, replay)
    before = run_episodes(policy, synthetic_scene, people, replay)
    assert [r.path_xy_m.tolist() for r in again] == [r.path_xy_m.tolist() for r in before]
    assert all(r.disturbance is None for r in again)
    # ORCA people moved: the observation is the crowd's, not the recording's.
    assert any(r.disturbance.near_people > 0 for r in first)


def test_bad_orca_settings_and_a_missing_pyrvo_are_one_line_errors(monkeypatch) -> None:
    with pytest.raises(DeepMotionError, match="OrcaConfig needs"):
        OrcaConfig(time_horizon_s=0.0)
    import sys

    monkeypatch.setitem(sys.modules, "pyrvo", None)  # import pyrvo raises ImportError
    from deepmotion.simulator.orca_crowd import load_pyrvo

    with pytest.raises(DeepMotionError, match=r"pip install 'deepmotion\[orca\]'"):
        load_pyrvo()


@pytest.mark.slow
def test_evaluate_in_an_orca_crowd_runs_end_to_end(
    synthetic_dir: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "orca"
    args = ["evaluate", "--method", "sfm", "--data", str(synthetic_dir), "--out", str(out)]
    assert main([*args, "--crowd", "orca", "--no-figures"]) == 0
    results = load_results(out / "results.json")
    entry = results["methods"]["sfm"]
    assert results["config"]["sim"]["crowd"] == "orca"
    assert results["config"]["orca_model"]["time_horizon_s"] == OrcaConfig().time_horizon_s
    episodes = json.loads((out / "episodes.json").read_text())["sfm"]
    assert entry["disturbance"]["n"] == entry["n"] == len(episodes)
    assert entry["vs_straight_line"]["n"] == entry["n"]


def test_crowd_calibrate_runs_for_orca(tmp_path: Path, capsys) -> None:
    # Three people walking apart in parallel (nobody to avoid): ORCA's people walk as recorded.
    rows = []
    for k in range(20):
        rows += [(10 * k, 1, 0.4 * k, 0.0), (10 * k, 2, 0.4 * k, 3.0), (10 * k, 3, 10.0, 0.4 * k)]
    scene_dir = write_scene(tmp_path / "walkers", None, np.eye(3), rows)
    c = calibrate(load_scene(scene_dir), crowd="orca")
    assert c.people == 3 and c.reached == 1.0
    assert c.contacts_per_person == 0.0 == c.recorded_contacts_per_person
    # ORCA starts at the annotated velocity (no lag from rest): all but exact.
    assert c.mean_error_m < 0.3
    assert c.mean_error_m == pytest.approx(c.free_error_m, abs=0.01)
    assert main(["crowd", "calibrate", str(scene_dir), "--crowd", "orca", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["mode"] == "orca" and printed["orca"]["margin_m"] == OrcaConfig().margin_m
    assert printed["scenes"][0]["mean_error_m"] == pytest.approx(c.mean_error_m)
    with pytest.raises(DeepMotionError, match="calibrate takes a simulated crowd"):
        calibrate(load_scene(scene_dir), crowd="replay")
