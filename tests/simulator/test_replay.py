from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deepmotion import DeepMotionError, load_scene, simulate_scan
from deepmotion.simulator import Action, ReplayBatch, SimConfig, build_state, encode_target
from tests.helpers import metric_homography, write_scene


def _corridor(tmp_path: Path):
    """20 m x 10 m, a wall at x >= 15 m. Person 1 walks +x from (5, 5); person 2 stands at
    (6, 5.3) for frames 0..12; person 3 walks -y from (10, 9)."""
    occ = np.zeros((200, 400), bool)
    occ[:, 300:] = True  # x >= 15 m
    rows = [(6 * k, 1, 5.0 + 0.5 * k, 5.0) for k in range(8)]
    rows += [(6 * k, 2, 6.0, 5.3) for k in range(3)]
    rows += [(6 * k, 3, 10.0, 9.0 - 0.5 * k) for k in range(8)]
    return load_scene(write_scene(tmp_path / "c", occ, metric_homography(0.05, 200), rows))


def _act(n: int, heading: float, speed: float) -> Action:
    return Action(np.full(n, heading), np.full(n, speed))


def test_encode_target_one_hot_and_distance() -> None:
    t = encode_target(np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([[0.0, 2.0], [0.0, 0.0]]))
    assert t.shape == (2, 361)
    assert t[0, 90] == 1.0 and t[0, :360].sum() == 1.0 and t[0, 360] == pytest.approx(2.0)
    assert t[1, 225] == 1.0 and t[1, 360] == pytest.approx(np.sqrt(2))
    # floor of the angle: 0.9 degrees is bin 0, 359.9 degrees is bin 359
    a = np.radians([0.9, 359.9])
    t2 = encode_target(np.zeros((2, 2)), np.stack([np.cos(a), np.sin(a)], axis=1))
    assert t2[0, 0] == 1.0 and t2[1, 359] == 1.0


def test_reset_uses_the_first_scan_twice_and_starts_at_the_person(tmp_path: Path) -> None:
    scene = _corridor(tmp_path)
    batch = ReplayBatch(scene, [1])
    obs = batch.reset()
    assert obs.state.shape == (1, 2, 721) and obs.state.dtype == np.float32
    np.testing.assert_array_equal(obs.state[0, 0], obs.state[0, 1])
    np.testing.assert_allclose(obs.robot_xy_m[0], [5.0, 5.0])
    np.testing.assert_allclose(obs.goal_xy_m[0], [8.5, 5.0])
    scan = simulate_scan(scene, 0, np.array([5.0, 5.0]), exclude=1)
    np.testing.assert_allclose(obs.state[0, 1, :360], scan, rtol=1e-6)
    target = encode_target(np.array([5.0, 5.0]), np.array([8.5, 5.0]))
    np.testing.assert_array_equal(obs.state[0, 1, 360:], target)


def test_holonomic_step_then_state_holds_both_scans(tmp_path: Path) -> None:
    scene = _corridor(tmp_path)
    batch = ReplayBatch(scene, [1])
    first = batch.reset()
    obs = batch.step(_act(1, 90.0, 1.0))  # 0.4 m along +y
    np.testing.assert_allclose(obs.robot_xy_m[0], [5.0, 5.4], atol=1e-12)
    np.testing.assert_allclose(obs.robot_velocity_mps[0], [0.0, 1.0], atol=1e-12)
    np.testing.assert_array_equal(obs.state[0, 0, :360], first.state[0, 1, :360])
    expected = simulate_scan(scene, 6, np.array([5.0, 5.4]), exclude=1)
    np.testing.assert_allclose(obs.state[0, 1, :360], expected, rtol=1e-6)
    np.testing.assert_array_equal(
        obs.state[0],
        build_state(
            first.state[0, 1, :360], expected, encode_target(obs.robot_xy_m[0], obs.goal_xy_m[0])
        ),
    )


def test_speed_is_clipped_to_the_maximum(tmp_path: Path) -> None:
    scene = _corridor(tmp_path)
    batch = ReplayBatch(scene, [1])
    batch.reset()
    obs = batch.step(_act(1, 270.0, 10.0))
    np.testing.assert_allclose(obs.robot_xy_m[0], [5.0, 5.0 - 2.5 * 0.4], atol=1e-12)
    obs = batch.step(_act(1, 270.0, -3.0))  # negative speed: stand still
    np.testing.assert_allclose(obs.robot_xy_m[0], [5.0, 4.0], atol=1e-12)


def test_wall_stops_the_move_and_counts_one_contact(tmp_path: Path) -> None:
    scene = _corridor(tmp_path)
    batch = ReplayBatch(scene, [3], SimConfig(max_steps=12))
    batch.reset()
    for _ in range(12):
        obs = batch.step(_act(1, 0.0, 2.5))  # straight into the wall at x = 14.975 m
    x = obs.robot_xy_m[0, 0]
    assert 14.975 - 0.06 < x < 14.975 + 1e-9
    rec = batch.records()[0]
    assert rec.wall_contacts == 1  # pushing against the wall for several steps is one event
    assert rec.end == "timeout" and rec.steps == 12


def test_goal_ends_the_episode(tmp_path: Path) -> None:
    scene = _corridor(tmp_path)
    batch = ReplayBatch(scene, [1])
    batch.reset()
    obs = batch.step(_act(1, 0.0, 2.5))
    obs = batch.step(_act(1, 0.0, 2.5))
    obs = batch.step(_act(1, 0.0, 2.5))  # 3 m: 0.5 m short of the goal -> reached
    assert batch.done and not obs.active[0]
    rec = batch.records()[0]
    assert rec.end == "goal" and rec.steps == 3
    assert rec.path_xy_m.shape == (4, 2)
    # an ended episode no longer moves
    batch.step(_act(1, 0.0, 2.5))
    assert batch.records()[0].path_xy_m.shape == (4, 2)


def test_people_contacts_count_once_per_encounter(tmp_path: Path) -> None:
    scene = _corridor(tmp_path)  # person 2 stands at (6, 5.3) for frames 0..12
    batch = ReplayBatch(scene, [1], SimConfig(max_steps=3))
    batch.reset()
    batch.step(Action(np.array([np.degrees(np.arctan2(0.3, 1.0))]), np.array([2.5])))
    batch.step(_act(1, 0.0, 0.0))  # still touching person 2 at frame 12
    batch.step(_act(1, 0.0, 0.0))  # person 2 is gone at frame 18
    rec = batch.records()[0]
    assert rec.contacts == 1
    assert rec.min_gap_m == 0.0
    assert rec.gaps_m[0] == pytest.approx(np.hypot(1.0, 0.3) - 0.4)
    assert rec.gaps_m[1] == 0.0 and rec.gaps_m[3] > 3.0  # person 2 gone; person 3 far


def test_batch_episodes_are_independent(synthetic_scene) -> None:
    pids = synthetic_scene.people[:6]
    together = ReplayBatch(synthetic_scene, pids, SimConfig(max_steps=5))
    together.reset()
    for _ in range(5):
        together.step(_act(6, 30.0, 1.0))
    for i, pid in enumerate(pids):
        alone = ReplayBatch(synthetic_scene, [pid], SimConfig(max_steps=5))
        alone.reset()
        for _ in range(5):
            alone.step(_act(1, 30.0, 1.0))
        a, b = together.records()[i], alone.records()[0]
        np.testing.assert_allclose(a.path_xy_m, b.path_xy_m)
        assert a.contacts == b.contacts and a.end == b.end


def test_bad_actions_and_people_are_refused(synthetic_scene, tmp_path: Path) -> None:
    batch = ReplayBatch(synthetic_scene, synthetic_scene.people[:2])
    with pytest.raises(DeepMotionError, match="shape"):
        batch.step(_act(3, 0.0, 1.0))
    with pytest.raises(DeepMotionError, match="non-finite"):
        batch.step(Action(np.array([np.nan, 0.0]), np.array([1.0, 1.0])))
    with pytest.raises(DeepMotionError, match="no person"):
        ReplayBatch(synthetic_scene, [99999])


def test_people_gaps_are_centre_distance_minus_both_radii(tmp_path: Path) -> None:
    from deepmotion.simulator.accounting import people_gaps_m

    scene = _corridor(tmp_path)
    config = SimConfig(robot_radius_m=0.25, person_radius_m=0.2)
    # Robot replacing person 1 at (6, 5) at frame 0: person 2 at (6, 5.3), person 3 at (10, 9).
    ids, gaps = people_gaps_m(
        scene, np.array([0, 0]), np.array([[6.0, 5.0], [6.0, 5.0]]), np.array([1, 2]), config
    )
    by_id = {int(i): g for i, g in zip(ids[0], gaps[0], strict=True) if i >= 0}
    assert set(by_id) == {2, 3}
    assert by_id[2] == pytest.approx(0.3 - 0.45)  # overlapping: negative, not floored
    assert by_id[3] == pytest.approx(np.hypot(4.0, 4.0) - 0.45)
    # The excluded person is absent (id -1, gap inf) for the second robot.
    row = {int(i) for i in ids[1] if i >= 0}
    assert row == {1, 3} and np.isinf(gaps[1][ids[1] < 0]).all()
    # At a frame nobody is annotated: nobody.
    ids, gaps = people_gaps_m(scene, np.array([1]), np.array([[6.0, 5.0]]), np.array([1]), config)
    assert (ids < 0).all() and np.isinf(gaps).all()
