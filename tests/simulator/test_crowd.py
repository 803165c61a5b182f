"""The reactive crowd: people who make way, each episode its own crowd, and the disturbance."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from deepmotion import DeepMotionError, load_scene
from deepmotion.data.scene import Scene
from deepmotion.evaluation.baselines import make_baseline
from deepmotion.evaluation.metrics import summarize
from deepmotion.evaluation.runner import run_episodes
from deepmotion.simulator import Action, ReplayBatch, SimConfig
from deepmotion.simulator.crowd import CrowdConfig, ReactiveCrowd, plan_crowd
from deepmotion.simulator.recorded import recorded_episodes
from tests.helpers import metric_homography, write_scene

REACTIVE = SimConfig(crowd="reactive")


def _walk(pid: int, start: tuple[float, float], step: tuple[float, float], n: int, f0: int = 0):
    """Rows of a person walking ``n`` annotations from ``start`` by ``step`` per annotation
    (every 10 frames: 0.4 s)."""
    return [(f0 + 10 * k, pid, start[0] + step[0] * k, start[1] + step[1] * k) for k in range(n)]


def _empty_scene(tmp_path: Path, rows, name: str = "s") -> Scene:
    return load_scene(write_scene(tmp_path / name, None, np.eye(3), rows))


def _run_crowd(
    scene: Scene, steps: int, config: CrowdConfig | None = None, kind: type = ReactiveCrowd
) -> tuple:
    """Everyone simulated by a crowd of class ``kind`` (nobody replaced, no robot); positions
    (T, Q, 2), NaN when absent."""
    config = config or CrowdConfig()
    plan = plan_crowd(scene, np.array([scene.frames[0]]), np.array([-1]), steps, config)
    crowd = kind(scene, plan, config, SimConfig())
    history = [np.where(crowd.present[0][:, None], crowd.xy_m[0], np.nan)]
    for _ in range(steps):
        crowd.step(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1, bool))
        history.append(np.where(crowd.present[0][:, None], crowd.xy_m[0], np.nan))
    return crowd, np.array(history)


def test_two_people_walking_head_on_pass_each_other_without_contact(tmp_path: Path) -> None:
    # Exactly on one line, towards each other at 1.25 m/s: the plain social force model only
    # brakes (the forces are along the line); the sidestep term makes them pass.
    rows = _walk(1, (0.0, 5.0), (0.5, 0.0), 21) + _walk(2, (10.0, 5.0), (-0.5, 0.0), 21)
    scene = _empty_scene(tmp_path, rows)
    crowd, xy = _run_crowd(scene, 60)
    gap = np.linalg.norm(xy[:, 0] - xy[:, 1], axis=-1)
    both = np.isfinite(gap)
    assert both.sum() > 10
    assert gap[both].min() > CrowdConfig().forces.person_d_m  # never touched
    assert crowd.reached[0].all()  # both left at their goals, on the far side
    assert np.nanmax(np.abs(xy[..., 1] - 5.0)) > 0.1  # they stepped aside to pass
    # Without the sidestep they do not pass cleanly (the term is what makes them pass).
    plain = dataclasses.replace(CrowdConfig(), sidestep_factor=0.0)
    _, xy_plain = _run_crowd(scene, 60, plain)
    gap_plain = np.linalg.norm(xy_plain[:, 0] - xy_plain[:, 1], axis=-1)
    stuck = np.nanmax(np.abs(xy_plain[..., 1] - 5.0)) < 1e-6
    assert stuck or np.nanmin(gap_plain) <= CrowdConfig().forces.person_d_m


def _corridor(tmp_path: Path) -> Scene:
    """A 20 m corridor, 4 m wide (walls below y = 3 and above y = 7). Person 9 (the robot's)
    stands at (10, 5) and has a goal 1.5 m ahead; person 1 walks +x along y = 5 straight
    through (10, 5) at 1.25 m/s, from x = 2 to x = 18."""
    occ = np.zeros((200, 400), bool)
    occ[:60] = True  # rows 0..59: y >= 7 m (row 0 is y = 9.95 m)
    occ[140:] = True  # y < 3 m
    rows = _walk(1, (2.0, 5.0), (0.5, 0.0), 33)
    rows += [(0, 9, 10.0, 5.0), (320, 9, 11.5, 5.0)]
    return load_scene(write_scene(tmp_path / "corridor", occ, metric_homography(0.05, 200), rows))


class _StandStill:
    name = "stand_still"

    def reset(self, n_episodes: int) -> None:
        pass

    def act(self, observation) -> Action:
        n = len(observation.robot_xy_m)
        return Action(np.zeros(n), np.zeros(n))


def standing_robot_path(batch: ReplayBatch) -> tuple[np.ndarray, object]:
    """Run one episode of ``batch`` with the robot standing still: the positions (K, 2) of the
    first person present at each step they are, and the episode's record."""
    path = []
    while not batch.done:
        obs = batch.step(_StandStill().act(batch.observation()))
        present = obs.people_present[0]
        if present.any():
            path.append(obs.people_xy_m[0][present][0])
    (record,) = batch.records()
    return np.array(path), record


@pytest.mark.slow
def test_a_robot_standing_in_a_corridor_is_walked_around_not_through(tmp_path: Path) -> None:
    scene = _corridor(tmp_path)
    config = SimConfig(max_steps=60)
    # Replayed, the person walks through the robot.
    (replayed,) = run_episodes(_StandStill(), scene, [9], config)
    assert replayed.contacts == 1
    assert replayed.disturbance is None
    # Reactive, the person goes round it, stays in the corridor and reaches the far end.
    reactive = dataclasses.replace(config, crowd="reactive")
    batch = ReplayBatch(scene, [9], reactive)
    path, record = standing_robot_path(batch)
    assert record.contacts == 0 and record.close_contacts == 0
    assert record.min_gap_m > 0.0
    assert path[:, 0].max() > 16.0  # past the robot
    assert np.abs(path[:, 1] - 5.0).max() > 0.3  # stepped aside
    assert 3.0 < path[:, 1].min() and path[:, 1].max() < 7.0  # between the walls
    crowd = batch.crowd
    assert crowd is not None and crowd.reached[0, 0]
    # What standing in the way cost them: a detour and a delay.
    assert record.disturbance.near_people == 1
    assert record.disturbance.extra_path_m > 0.05
    assert record.disturbance.delay_s > 0.0


def test_the_disturbance_of_a_robot_replaying_its_persons_track_is_near_zero(
    tmp_path: Path,
) -> None:
    # Person 1 walks +x along y = 0; person 2 walks -x along y = 1.5 and passes them at 1.5 m.
    rows = _walk(1, (0.0, 0.0), (0.5, 0.0), 21) + _walk(2, (10.0, 1.5), (-0.5, 0.0), 21)
    scene = _empty_scene(tmp_path, rows)
    (replayed,) = recorded_episodes(scene, [1], REACTIVE)
    assert replayed.steps == 20 and np.array_equal(replayed.path_xy_m, scene.track(1).xy_m)
    cost = replayed.disturbance
    assert cost.near_people == 1  # person 2 came within 2 m
    assert abs(cost.extra_path_m) < 0.05 and abs(cost.delay_s) < 0.1
    # A robot that walks at person 2 instead costs them a detour.
    rows = _walk(1, (0.0, 1.5), (0.5, 0.0), 21) + _walk(2, (10.0, 1.5), (-0.5, 0.0), 21)
    head_on = _empty_scene(tmp_path, rows, "head_on")
    (line,) = run_episodes(make_baseline("straight_line_oracle"), head_on, [1], REACTIVE)
    assert line.disturbance.near_people == 1
    assert line.disturbance.extra_path_m > max(0.1, 10 * abs(cost.extra_path_m))
    assert line.disturbance.delay_s > max(0.1, 10 * abs(cost.delay_s))


@pytest.mark.slow
def test_each_episode_has_its_own_crowd(tmp_path: Path) -> None:
    # Persons 1 and 2 walk at each other; episode 0 replaces 1, episode 1 replaces 2.
    rows = _walk(1, (0.0, 5.0), (0.5, 0.0), 21) + _walk(2, (10.0, 5.2), (-0.5, 0.0), 21)
    scene = _empty_scene(tmp_path, rows)
    batch = ReplayBatch(scene, [1, 2], REACTIVE)
    assert batch.crowd is not None
    assert batch.crowd.plan.ids.tolist() == [[2], [1]]  # the other one, simulated
    obs = batch.observation()
    assert obs.people_present.sum(axis=1).tolist() == [1, 1]
    # The robots never see each other: each sees its own simulated person, not the robot.
    np.testing.assert_allclose(obs.people_xy_m[0, 0], [10.0, 5.2])
    np.testing.assert_allclose(obs.people_xy_m[1, 0], [0.0, 5.0])
    # Batched or one at a time: the same episodes.
    policy = make_baseline("straight_line_oracle")
    together = run_episodes(policy, scene, [1, 2], REACTIVE)
    alone = [run_episodes(policy, scene, [p], REACTIVE)[0] for p in (1, 2)]
    for a, b in zip(together, alone, strict=True):
        np.testing.assert_allclose(a.path_xy_m, b.path_xy_m, atol=1e-9)
        assert a.contacts == b.contacts
        assert a.disturbance.near_people == b.disturbance.near_people
        assert a.disturbance.extra_path_m == pytest.approx(b.disturbance.extra_path_m, abs=1e-9)


def test_people_enter_at_their_recorded_start_and_leave_at_their_goal(tmp_path: Path) -> None:
    # Person 3 enters at frame 40 (step 4 of an episode starting at frame 0) at (5, 8).
    rows = _walk(1, (0.0, 0.0), (0.5, 0.0), 21) + _walk(3, (5.0, 8.0), (0.0, -0.5), 9, f0=40)
    scene = _empty_scene(tmp_path, rows)
    batch = ReplayBatch(scene, [1], REACTIVE)
    crowd = batch.crowd
    assert crowd.plan.enter_step.tolist() == [[4]]
    assert crowd.plan.v0_mps[0, 0] == pytest.approx(scene.person_speed_mps(3))
    policy = make_baseline("straight_line_oracle")
    seen = []
    while not batch.done:
        obs = batch.step(policy.act(batch.observation()))
        seen.append(obs.people_present[0].any())
        if batch.t == 4:
            np.testing.assert_allclose(obs.people_xy_m[0][obs.people_present[0]][0], [5.0, 8.0])
    assert not any(seen[:3]) and seen[3]  # absent until step 4
    assert crowd.reached[0, 0]
    left = crowd.left_step[0, 0]
    assert 8 <= left <= 4 + 9  # about the recorded duration (8 steps), not longer
    goal_m = np.linalg.norm(crowd.xy_m[0, 0] - scene.track(3).goal_xy_m)
    assert goal_m <= CrowdConfig().goal_tolerance_m


def test_a_standing_person_stays_until_their_recorded_end(tmp_path: Path) -> None:
    rows = _walk(1, (0.0, 0.0), (0.5, 0.0), 21) + [(10 * k, 4, 5.0, 6.0) for k in range(12)]
    scene = _empty_scene(tmp_path, rows)
    crowd, xy = _run_crowd(scene, 30)
    q = list(crowd.plan.ids[0]).index(4)
    assert crowd.left_step[0, q] == 11 and crowd.reached[0, q]
    # Where they stand (person 1 passes 6 m away and barely pushes them).
    np.testing.assert_allclose(xy[:11, q], np.tile([5.0, 6.0], (11, 1)), atol=0.01)


@pytest.mark.slow
def test_reactive_mode_has_a_disturbance_and_replay_does_not(synthetic_scene: Scene) -> None:
    people = synthetic_scene.usable_people[:8]
    policy = make_baseline("sfm")
    replay = summarize(run_episodes(policy, synthetic_scene, people), n_resamples=50)
    reactive_records = run_episodes(policy, synthetic_scene, people, REACTIVE)
    reactive = summarize(reactive_records, n_resamples=50)
    assert replay["disturbance"] is None
    d = reactive["disturbance"]
    assert d["n"] == len(people) and set(d["ci95"]) == {"extra_path_m", "delay_s", "near_people"}
    assert d["near_people"] > 0
    assert d["ci95"]["near_people"][0] <= d["near_people"] <= d["ci95"]["near_people"][1]
    # The privileged people fields come from the simulated crowd.
    batch = ReplayBatch(synthetic_scene, people, REACTIVE)
    obs = batch.observation()
    ids, xy, _vel, present = batch.crowd.people()
    np.testing.assert_array_equal(obs.people_present, present)
    np.testing.assert_array_equal(obs.people_xy_m[present], xy[present])
    assert not np.isin(ids, people[:1]).any(axis=1)[0]  # episode 0's person is not in its crowd


def test_bad_crowd_settings_are_one_line_errors() -> None:
    with pytest.raises(DeepMotionError, match="crowd must be one of replay, reactive"):
        SimConfig(crowd="recorded")
    with pytest.raises(DeepMotionError, match="CrowdConfig needs"):
        CrowdConfig(near_m=-1.0)
    with pytest.raises(DeepMotionError, match="CrowdConfig needs"):
        CrowdConfig(neighbours=0)
