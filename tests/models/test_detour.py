"""The detour (deepmotion.models.detour): walls found in a scan, people left out; a blocked
goal shown round the near end of the wall; nothing changes where the way is clear."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deepmotion.errors import DeepMotionError
from deepmotion.models.detour import (
    DetourConfig,
    DetourPolicy,
    blocked_by_walls,
    detour_state,
    scan_walls,
    with_detour,
)
from deepmotion.simulator import ReplayBatch, SimConfig
from deepmotion.simulator.encoding import N_BINS, build_state, encode_target
from deepmotion.simulator.lidar import beam_directions
from deepmotion.simulator.policy import Action, Observation
from tests.simulator.test_route import GOAL, START, walled_scene

RANGE_M = 30.0


def _scan(walls: list[tuple[tuple[float, float], tuple[float, float]]], people=()) -> np.ndarray:
    """Ranges (360,) from the origin to segments ``(a, b)`` and person discs (centre, r 0.2 m)."""
    d = beam_directions(N_BINS)
    ranges = np.full(N_BINS, RANGE_M)
    for a, b in walls:
        a, b = np.array(a), np.array(b)
        e = b - a
        den = d[:, 0] * (-e[1]) - d[:, 1] * (-e[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (a[0] * (-e[1]) - a[1] * (-e[0])) / den  # along the beam
            s = (d[:, 0] * a[1] - d[:, 1] * a[0]) / den  # along the wall
        hit = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
        ranges = np.where(hit, np.minimum(ranges, t), ranges)
    for c in people:
        c = np.array(c)
        along = d @ c
        miss2 = c @ c - along**2
        hit = (along > 0) & (miss2 <= 0.2**2)
        ranges = np.where(
            hit, np.minimum(ranges, along - np.sqrt(np.maximum(0.2**2 - miss2, 0))), ranges
        )
    return ranges


def _state(scan: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
    target = encode_target(np.zeros(2), np.array(goal, dtype=np.float64))
    return build_state(scan, scan, target)[None]


def _wall_points(scan: np.ndarray, config: DetourConfig | None = None) -> np.ndarray:
    walls = scan_walls(scan[None], RANGE_M, config or DetourConfig())
    a, _ = walls.segment_ends(0)
    return a


def test_a_wall_is_found_and_people_are_not() -> None:
    wall = [((-4.0, 2.0), (6.0, 2.0))]
    people = [(3.0, -1.0), (-2.0, -2.5), (0.0, -3.0), (0.4, -3.0)]  # one alone, a close pair
    points = _wall_points(_scan(wall, people))
    assert len(points) > 20
    np.testing.assert_allclose(points[:, 1], 2.0, atol=1e-6)  # every wall point on the wall
    assert points[:, 0].min() < -3.5 and points[:, 0].max() > 5.5
    assert len(_wall_points(_scan([], people))) == 0
    assert len(_wall_points(np.full(N_BINS, RANGE_M))) == 0  # nothing seen: no wall


def test_a_wall_seen_at_a_grazing_angle_is_one_wall_by_its_line() -> None:
    # 0.5 m beside a long wall: its far returns lie metres apart, on one line
    scan = _scan([((-1.0, 0.5), (25.0, 0.5))])
    far = _wall_points(scan)[:, 0].max()
    near_only = _wall_points(scan, DetourConfig(collinear_m=0.0))[:, 0].max()
    assert near_only < 10.0 < far


def test_the_straight_line_is_blocked_by_a_wall_only() -> None:
    config = DetourConfig()
    wall = [((-1.0, 1.0), (12.0, 1.0))]
    goals = np.array([[8.0, 4.0], [8.0, -4.0], [8.0, 0.8], [8.0, 0.5]])  # 0.2, 0.5 m off it
    walls = scan_walls(np.repeat(_scan(wall)[None], 4, axis=0), RANGE_M, config)
    assert blocked_by_walls(walls, goals, config).tolist() == [True, False, True, False]
    person = scan_walls(_scan([], [(4.0, 2.0)])[None], RANGE_M, config)
    assert not blocked_by_walls(person, np.array([[8.0, 4.0]]), config)[0]


def test_a_blocked_goal_is_shown_round_the_near_end_and_a_clear_one_is_left_alone() -> None:
    # the wall's left end 1.4 m away, its right end 12 m: the way round the left is shorter
    scan = _scan([((-1.0, 1.0), (12.0, 1.0))])
    state = _state(scan, (8.0, 4.0))
    shown, used = detour_state(state, RANGE_M)
    assert used.tolist() == [True]
    np.testing.assert_array_equal(shown[:, :, :N_BINS], state[:, :, :N_BINS])  # scans kept
    target = shown[0, 1, N_BINS:]
    bearing = (int(np.argmax(target[:N_BINS])) + 0.5) % 360
    assert 135.0 < bearing < 180.0  # up and left, past the wall's left end at 135 degrees
    assert target[N_BINS] > np.hypot(8.0, 4.0) + 1.0  # at the route's length
    np.testing.assert_array_equal(shown[0, 0, N_BINS:], target)  # both rows carry it
    clear = _state(scan, (8.0, -4.0))
    same, used = detour_state(clear, RANGE_M)
    assert not used.any()
    np.testing.assert_array_equal(same, clear)


class _StateGoal:
    """Walks at 1 m/s towards the goal the state's target shows (as a network reads it)."""

    name = "state_goal"

    def reset(self, n_episodes: int) -> None:
        pass

    def act(self, observation: Observation) -> Action:
        bins = np.argmax(observation.state[:, 1, N_BINS : 2 * N_BINS], axis=1)
        n = len(bins)
        return Action(heading_deg=bins + 0.5, speed_mps=np.ones(n))


def _drive(policy, scene) -> object:
    batch = ReplayBatch(scene, [1], SimConfig())
    policy.reset(1)
    obs = batch.reset()
    while not batch.done:
        obs = batch.step(policy.act(obs))
    return batch.records()[0]


@pytest.mark.slow
def test_in_closed_loop_the_detour_goes_round_a_wall_that_holds_the_policy_alone(
    tmp_path: Path,
) -> None:
    scene = walled_scene(tmp_path)  # a wall at y = 5 m from x = 5 m on, between START and GOAL
    held = _drive(_StateGoal(), scene)
    detoured_policy = DetourPolicy(_StateGoal())
    detoured = _drive(detoured_policy, scene)
    assert held.end == "timeout"
    assert detoured.end == "goal" and detoured_policy.detoured_steps > 0
    path = np.array(detoured.path_xy_m)
    crossing = path[np.argmax(path[:, 1] > 5.0)]
    assert crossing[0] < 5.0  # round the wall's left end, never through it
    assert np.linalg.norm(path[-1] - np.array(GOAL)) <= 0.5
    assert np.allclose(path[0], START, atol=0.5)


def test_only_deepmotion_plus_detours_and_bad_settings_are_one_clear_error() -> None:
    inner = _StateGoal()
    assert isinstance(with_detour(inner, "deepmotion_plus"), DetourPolicy)
    assert with_detour(inner, "deepmotion_plus", detour=False) is inner
    assert with_detour(inner, "deepmotion_lstm") is inner
    with pytest.raises(DeepMotionError, match="DetourConfig needs"):
        DetourConfig(min_wall_m=0.0)
    with pytest.raises(DeepMotionError, match="DetourConfig needs"):
        DetourConfig(incidence_deg=float("nan"))
    with pytest.raises(DeepMotionError, match="shape"):
        detour_state(np.zeros((3, 721), np.float32), RANGE_M)


@pytest.mark.slow
def test_evaluate_drives_deepmotion_plus_round_walls_unless_told_not_to(tmp_path: Path) -> None:
    from deepmotion.cli.main import main
    from deepmotion.evaluation.results import load_results
    from deepmotion.models.checkpoint import load_policy, save_checkpoint
    from tests.export.test_onnx import small_model
    from tests.models.tiny import TINY

    walled_scene(tmp_path)  # writes tmp_path / "walled"
    ckpt = save_checkpoint(
        tmp_path / "plus.pt", small_model("deepmotion_plus"), TINY["deepmotion_plus"]
    )
    assert isinstance(load_policy(ckpt), DetourPolicy)
    assert not isinstance(load_policy(ckpt, detour=False), DetourPolicy)
    keys = {}
    for flag in ([], ["--no-detour"]):
        out = tmp_path / f"eval{len(flag)}"
        args = ["evaluate", "--checkpoint", str(ckpt), "--split", "all", "--max-steps", "10"]
        args += ["--data", str(tmp_path / "walled"), "--out", str(out), "--no-figures", *flag]
        assert main(args) == 0
        results = load_results(out / "results.json")
        (keys[len(flag)],) = results["methods"]
        assert ("detour" in results["config"]) is not bool(flag)
    assert keys == {0: "deepmotion_plus", 1: "deepmotion_plus@nodetour"}


def test_beams_at_the_lidar_range_saw_nothing(tmp_path: Path) -> None:
    # a 6 m LiDAR in the open: every beam reads 6 m. At that range they are no returns; read
    # as returns they would be a ring of wall round the robot
    ring = _state(np.full(N_BINS, 6.0), (10.0, 0.0))
    _, used = detour_state(ring, 6.0)
    assert not used.any()
    _, misread = detour_state(ring, 30.0)
    assert misread.all()
    # the simulator tells policies its LiDAR's range
    scene = walled_scene(tmp_path)
    for range_m in (6.0, 30.0):
        obs = ReplayBatch(scene, [1], SimConfig(lidar_range_m=range_m)).reset()
        assert obs.lidar_range_m == range_m


def _dense_close_segments(points_m: np.ndarray, goals_m: np.ndarray, config: DetourConfig):
    """The wall test of step 2 on every segment (as it was before it skipped the far ones)."""
    d = np.linalg.norm(goals_m, axis=1)[:, None]
    s = np.minimum(config.clearance_m + config.cell_m, d)
    unit = np.where(d > 1e-9, goals_m / np.maximum(d, 1e-9), [1.0, 0.0])
    c, n = unit.T[..., None]
    x = points_m[..., 0] * c + points_m[..., 1] * n
    y = points_m[..., 1] * c - points_m[..., 0] * n
    nxt = (np.arange(x.shape[1]) + 1) % x.shape[1]
    x2, y2 = x[:, nxt], y[:, nxt]
    to_line = np.hypot(x - np.clip(x, s, d), y)
    gap = np.minimum(to_line, to_line[:, nxt])
    ex, ey = x2 - x, y2 - y
    length2 = np.maximum(ex * ex + ey * ey, 1e-12)
    for end in (s, d):
        t = np.clip(((end - x) * ex - y * ey) / length2, 0.0, 1.0)
        gap = np.minimum(gap, np.hypot(x + t * ex - end, y + t * ey))
    with np.errstate(divide="ignore", invalid="ignore"):
        across = x - ex * y / ey
    crossing = (y * y2 < 0) & (across > s) & (across < d)
    return crossing | (gap < config.clearance_m)


def test_the_wall_test_skips_only_segments_it_would_not_find_close() -> None:
    from deepmotion.models.detour import close_segments

    rng = np.random.default_rng(0)
    config = DetourConfig()
    directions = beam_directions(N_BINS)
    found = 0
    for trial in range(300):
        n = int(rng.integers(1, 4))
        if trial % 3 == 0:  # scattered returns
            ranges = rng.uniform(0.5, RANGE_M, (n, N_BINS))
        elif trial % 3 == 1:  # a wall in front, nothing elsewhere
            ranges = np.full((n, N_BINS), RANGE_M)
            k = int(rng.integers(0, N_BINS - 40))
            ranges[:, k : k + 40] = rng.uniform(1, 5) / np.cos(np.radians(np.arange(40) - 20))
        else:  # close by, on a 0.1 m grid (ties with the clearance)
            ranges = np.round(rng.uniform(0.1, 4.0, (n, N_BINS)), 1)
        points = ranges[..., None] * directions[None]
        goals = rng.normal(0.0, 5.0, (n, 2)) * (rng.random((n, 1)) < 0.9)  # some at the robot
        if trial % 5 == 0:
            goals[0] = points[0, rng.integers(0, N_BINS)]  # a goal on a return
        want = _dense_close_segments(points, goals, config)
        np.testing.assert_array_equal(close_segments(points, goals, config), want)
        found += int(want.sum())
    assert found > 1000  # segments near the line were there to be found
