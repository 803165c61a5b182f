"""The README's Python examples, run on the synthetic scene."""

from __future__ import annotations

import numpy as np
import pytest

import deepmotion
from deepmotion.evaluation.metrics import summarize
from deepmotion.evaluation.runner import run_episodes
from deepmotion.simulator import Action, Observation, Policy, ReplayBatch, SimConfig, build_samples


class WalkAtGoal:
    """A user's own planner: heads at the goal at a fixed speed."""

    name = "walk_at_goal"

    def __init__(self, speed_mps: float) -> None:
        self.speed_mps = speed_mps

    def reset(self, n_episodes: int) -> None:
        self.n = n_episodes

    def act(self, observation: Observation) -> Action:
        to_goal = observation.goal_xy_m - observation.robot_xy_m
        heading = np.degrees(np.arctan2(to_goal[:, 1], to_goal[:, 0]))
        return Action(heading, np.full(len(heading), self.speed_mps))


@pytest.mark.slow
def test_readme_simulator_example(synthetic_dir) -> None:
    scene = deepmotion.load_scene(synthetic_dir)
    track = scene.track(scene.people[0])
    scan = deepmotion.simulate_scan(
        scene, frame=track.frames[0], xy=track.xy_m[0], exclude=track.person_id, range_m=30.0
    )
    assert scan.shape == (360,)
    batch = ReplayBatch(scene, scene.people[:8], SimConfig(lidar_range_m=30.0))
    obs = batch.reset()
    assert obs.state.shape == (8, 2, 721)
    while not batch.done:
        to_goal = obs.goal_xy_m - obs.robot_xy_m
        heading_deg = np.degrees(np.arctan2(to_goal[:, 1], to_goal[:, 0]))
        obs = batch.step(Action(heading_deg, np.full(batch.n, 1.2)))
    records = batch.records()
    assert {r.end for r in records} <= {"goal", "timeout"}
    assert any(r.end == "goal" for r in records)
    samples = build_samples(scene, scene.people)
    assert samples.rotated(37).scan_m.shape == samples.scan_m.shape


@pytest.mark.slow
def test_readme_custom_policy_is_scored_like_ours(synthetic_scene) -> None:
    planner = WalkAtGoal(1.2)
    assert isinstance(planner, Policy)
    records = run_episodes(planner, synthetic_scene, synthetic_scene.people[:10], SimConfig())
    summary = summarize(records)
    assert summary["n"] == 10
    assert summary["target"] == np.mean([r.end == "goal" for r in records]) > 0
    assert (
        summary["dtw"] > 0
        and summary["ci95"]["dtw"][0] <= summary["dtw"] <= summary["ci95"]["dtw"][1]
    )


def test_public_metrics_module() -> None:
    from deepmotion import metrics

    a = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    b = a + [0.0, 0.5]
    assert metrics.spd(a, b) == 3 * 0.25
    assert metrics.dtw(a, b) == 3 * 0.5
