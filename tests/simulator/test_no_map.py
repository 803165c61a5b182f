"""A scene without a map: the LiDAR sees people only, nothing stops a move, and the
environment, the render, the figures and the baselines work as they do with a map."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deepmotion import load_scene, simulate_scan
from deepmotion.data.scene import Scene
from deepmotion.evaluation.baselines import baseline_method
from deepmotion.evaluation.runner import evaluate
from deepmotion.simulator import Action, ReplayBatch, SimConfig
from deepmotion.simulator.lidar import beam_directions, scene_walls
from tests.helpers import metric_homography, write_four_column, write_scene

# Person 1 walks -x from (10, 5) to (6.5, 5); person 2 stands at (11, 5.3); person 3 at (8, 8).
ROWS = [(6 * k, 1, 10.0 - 0.5 * k, 5.0) for k in range(8)]
ROWS += [(6 * k, 2, 11.0, 5.3) for k in range(20)]
ROWS += [(6 * k, 3, 8.0, 8.0) for k in range(20)]


def _scenes(tmp_path: Path) -> tuple[Scene, Scene, Scene]:
    """The same people with a wall at x >= 15 m, as EWAP without map.png, and as a
    four-column file."""
    occ = np.zeros((200, 400), bool)
    occ[:, 300:] = True  # x >= 15 m on a 20 m x 10 m map of 5 cm pixels
    walled = load_scene(write_scene(tmp_path / "walled", occ, metric_homography(0.05, 200), ROWS))
    open_ = load_scene(write_scene(tmp_path / "open", None, metric_homography(0.05, 200), ROWS))
    four = load_scene(write_four_column(tmp_path / "four.txt", ROWS))
    return walled, open_, four


def test_a_map_less_scan_sees_the_people_only(tmp_path: Path) -> None:
    walled, open_, four = _scenes(tmp_path)
    assert len(scene_walls(open_)) == 0 and len(scene_walls(four)) == 0
    xy = np.array([10.0, 5.0])
    with_walls = simulate_scan(walled, 0, xy, exclude=1)
    scan = simulate_scan(open_, 0, xy, exclude=1)
    np.testing.assert_array_equal(scan, simulate_scan(four, 0, xy, exclude=1))
    # The wall 5 m ahead (+x) is seen with the map and not without it.
    assert with_walls[0] == pytest.approx(5.0, abs=0.06) and scan[0] == 30.0
    # Every beam either meets a person's disc or reads the range exactly.
    hit = scan < 30.0
    assert 0 < hit.sum() < 90
    ray = beam_directions()[hit] * scan[hit, None] + xy
    people = np.array([[11.0, 5.3], [8.0, 8.0]])
    gap = np.linalg.norm(ray[:, None, :] - people[None], axis=-1).min(axis=1)
    np.testing.assert_allclose(gap, 0.2, atol=1e-6)  # each return lies on a person's disc
    # Where a person is nearer than the wall, both scans agree; elsewhere no-map reads farther.
    np.testing.assert_array_equal(scan[hit], with_walls[hit])
    assert (scan >= with_walls).all() and (scan > with_walls).sum() > 50  # the wall's beams
    # Nobody in the scene but the robot: nothing at all.
    alone = simulate_scan(four, 1000, xy)
    assert (alone == 30.0).all()


def test_nothing_stops_a_move_without_a_map(tmp_path: Path) -> None:
    walled, open_, four = _scenes(tmp_path)
    ahead = Action(np.array([0.0]), np.array([2.5]))  # +x, 1 m per step, into x >= 15 m
    ends = {}
    for scene in (walled, open_, four):
        batch = ReplayBatch(scene, [1], SimConfig(max_steps=10))
        batch.reset()
        while not batch.done:
            batch.step(ahead)
        (record,) = batch.records()
        ends[scene.name] = (record.path_xy_m[-1, 0], record.wall_contacts)
    x, hits = ends["walled"]
    assert x < 15.0 and hits == 1  # the wall stop holds the robot at the wall
    assert ends["open"] == (pytest.approx(20.0), 0) and ends["four"] == ends["open"]


def test_baselines_run_on_a_map_less_scene(tmp_path: Path) -> None:
    _, _, four = _scenes(tmp_path)
    config = SimConfig(max_steps=30)
    for key in ("straight_line", "sfm", "dwa"):
        result = evaluate(baseline_method(key, train_speed_mps=1.2), [four], {"four": [1]}, config)
        (record,) = result.records
        assert record.wall_contacts == 0 and record.steps > 0, key
        assert result.summary["n"] == 1, key


@pytest.mark.slow
def test_the_env_and_the_render_work_without_a_map(tmp_path: Path) -> None:
    pytest.importorskip("gymnasium")
    from deepmotion.envs import CrowdReplayEnv
    from deepmotion.report.figures import plot_scan
    from deepmotion.report.render import render_episode

    _, _, four = _scenes(tmp_path)
    env = CrowdReplayEnv(four, render_mode="rgb_array")
    obs, info = env.reset(options={"person_id": 1})
    assert info["person_id"] == 1
    assert env.observation_space.contains(obs)
    # The distance bound holds the tracks' box (2..11 m by 5..8 m) and the walk.
    assert env.observation_space["target_distance_m"].high[0] >= np.hypot(9.0, 3.0)
    obs, _, _, _, _ = env.step(np.array([180.0, 1.0], np.float32))
    assert env.observation_space.contains(obs)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3
    env.close()

    class Still:
        name = "still"

        def reset(self, n_episodes: int) -> None:
            pass

        def act(self, observation):
            n = len(observation.robot_xy_m)
            return Action(np.zeros(n), np.zeros(n))

    record, n_frames = render_episode(
        Still(), four, 1, tmp_path / "four.gif", config=SimConfig(max_steps=3)
    )
    assert (
        record.wall_contacts == 0
        and n_frames == 4
        and (tmp_path / "four.gif").stat().st_size > 1000
    )
    assert plot_scan(four, 1, tmp_path / "scan.png", step=2).stat().st_size > 1000


@pytest.mark.realdata
def test_the_ucy_scenes_run_closed_loop_without_walls(zara01: Scene, students001: Scene) -> None:
    config = SimConfig(max_steps=60)
    for scene in (zara01, students001):
        people = {scene.name: scene.usable_people[:6]}
        for key in ("straight_line", "sfm", "dwa", "human_replay"):
            method = baseline_method(key, train_speed_mps=1.2)
            summary = evaluate(method, [scene], people, config, n_resamples=50).summary
            assert summary["n"] == 6 and summary["wall_collisions"] == 0, (scene.name, key)
            if key == "human_replay":
                assert summary["dtw"] == 0.0
    # In the dense crowd a scan from a recorded position sees many people and nothing else.
    busiest = int(np.argmax((students001.frame_table.ids >= 0).sum(axis=1)))
    frame = int(students001.frames[busiest])
    ids, xy = students001.positions_at(frame)
    scan = simulate_scan(students001, frame, xy[0], exclude=int(ids[0]))
    assert (scan < 30.0).sum() > 90
    ray = beam_directions()[scan < 30.0] * scan[scan < 30.0, None] + xy[0]
    gap = np.linalg.norm(ray[:, None, :] - xy[None, 1:], axis=-1).min(axis=1)
    np.testing.assert_allclose(gap, 0.2, atol=1e-5)
