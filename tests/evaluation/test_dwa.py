"""The ``dwa`` sampling planner on constructed scenes: passing, walls, empty scenes, shapes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from deepmotion.data.scene import Scene, load_scene
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.baselines import BASELINES, make_baseline
from deepmotion.evaluation.dwa import DWAConfig, DWAPolicy, plan
from deepmotion.evaluation.runner import run_episodes
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.replay import ReplayBatch
from tests.helpers import metric_homography

PIXEL_M, ROWS_PX, COLS_PX = 0.05, 200, 300  # a 15 m x 10 m map


def write_scene_with_velocities(
    folder: Path, tracks: dict[int, np.ndarray], occupied: np.ndarray | None = None
) -> Scene:
    """EWAP files for tracks (T, 2) sampled every 0.4 s (frame step 10), with the velocities
    (the central differences, as annotated) in obsmat.txt."""
    folder.mkdir(parents=True)
    lines = []
    for pid, xy in tracks.items():
        v = np.gradient(xy, 0.4, axis=0)
        for t, ((x, y), (vx, vy)) in enumerate(zip(xy, v, strict=True)):
            lines.append(
                f"{10 * t} {pid} {float(x)!r} 0 {float(y)!r} {float(vx)!r} 0 {float(vy)!r}"
            )
    (folder / "obsmat.txt").write_text("\n".join(sorted(lines, key=lambda s: int(s.split()[0]))))
    h = metric_homography(PIXEL_M, ROWS_PX)
    (folder / "H.txt").write_text("\n".join(" ".join(repr(float(v)) for v in r) for r in h))
    if occupied is None:
        occupied = np.zeros((ROWS_PX, COLS_PX), bool)
    Image.fromarray(occupied.astype(np.uint8) * 255).save(folder / "map.png")
    return load_scene(folder)


def line(start: tuple[float, float], end: tuple[float, float], n: int) -> np.ndarray:
    return np.linspace(start, end, n)


@pytest.fixture(scope="module")
def head_on(tmp_path_factory: pytest.TempPathFactory) -> Scene:
    """Person 1 walks +x at 1 m/s along y = 5; person 2 comes the other way 5 cm beside it."""
    folder = tmp_path_factory.mktemp("dwa") / "head_on"
    return write_scene_with_velocities(
        folder, {1: line((1.0, 5.0), (13.0, 5.0), 31), 2: line((13.0, 5.05), (1.0, 5.05), 31)}
    )


def test_dwa_passes_an_oncoming_person_where_the_straight_line_collides(head_on: Scene) -> None:
    (line_run,) = run_episodes(make_baseline("straight_line", train_speed_mps=1.0), head_on, [1])
    (dwa_run,) = run_episodes(DWAPolicy(), head_on, [1])
    assert line_run.contacts == 1 and line_run.close_contacts == 1
    assert dwa_run.end == "goal"
    assert dwa_run.contacts == 0 and dwa_run.close_contacts == 0
    # People move at constant velocity here, so the prediction is exact and the margin holds.
    assert dwa_run.min_gap_m >= DWAConfig().clearance_margin_m - 1e-9
    assert np.abs(dwa_run.path_xy_m[:, 1] - 5.0).max() > 0.3  # it stepped aside


def test_dwa_walks_straight_to_the_goal_when_nobody_is_there(tmp_path: Path) -> None:
    scene = write_scene_with_velocities(tmp_path / "empty", {1: line((2.0, 3.0), (11.0, 7.0), 25)})
    (dwa_run,) = run_episodes(DWAPolicy(), scene, [1])
    (oracle,) = run_episodes(make_baseline("straight_line_oracle"), scene, [1])
    assert dwa_run.end == "goal"
    # At the person's own speed, straight at the goal: the oracle's path, step for step.
    np.testing.assert_allclose(dwa_run.path_xy_m, oracle.path_xy_m, atol=1e-9)


def test_dwa_goes_around_a_pillar_the_straight_line_walks_into(tmp_path: Path) -> None:
    """A pillar of radius 0.5 m on the direct line from start to goal (the person's own path
    goes round it): the straight line is stopped by it for good, dwa walks round it."""
    rows = ROWS_PX - 1 - np.arange(ROWS_PX)  # pixel row -> y index from the bottom
    y = rows[:, None] * PIXEL_M
    x = np.arange(COLS_PX)[None, :] * PIXEL_M
    occupied = np.hypot(x - 6.0, y - 5.0) <= 0.5
    around = np.concatenate(
        [line((2.0, 5.0), (6.0, 6.2), 8)[:-1], line((6.0, 6.2), (10.0, 5.0), 8)], axis=0
    )
    scene = write_scene_with_velocities(tmp_path / "pillar", {1: around}, occupied)
    sim = SimConfig(max_steps=60)
    (straight,) = run_episodes(make_baseline("straight_line_oracle"), scene, [1], sim)
    (dwa_run,) = run_episodes(DWAPolicy(), scene, [1], sim)
    assert straight.wall_contacts >= 1 and straight.end == "timeout"
    assert dwa_run.wall_contacts == 0
    assert dwa_run.end == "goal"
    # It never came within the wall margin of the pillar (radius 0.5 m, pixels of 0.05 m).
    closest_m = np.hypot(dwa_run.path_xy_m[:, 0] - 6.0, dwa_run.path_xy_m[:, 1] - 5.0).min()
    assert closest_m >= 0.5 + DWAConfig().wall_margin_m - 2 * PIXEL_M


def test_plan_is_vectorised_over_episodes_candidates_and_people() -> None:
    config = DWAConfig()
    n, p = 5, 3
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 10, (n, 2))
    people = rng.uniform(0, 10, (n, p, 2))
    present = rng.random((n, p)) < 0.6
    people[~present] = np.nan
    velocity = np.where(present[..., None], rng.normal(0, 1, (n, p, 2)), np.nan)
    result = plan(config, xy, xy + 5.0, np.full(n, 1.2), 0.4, people, velocity, present, None)
    c = len(config.heading_offsets_deg) * len(config.speed_fractions) + 1
    assert config.n_candidates == c
    for name in ("heading_rad", "speed_mps", "gap_m", "into_wall", "valid", "score"):
        assert getattr(result, name).shape == (n, c), name
    assert result.choice.shape == (n,)
    # Episode by episode alone gives the same plan: no mixing between rows.
    for i in range(n):
        alone = plan(
            config,
            xy[i : i + 1],
            xy[i : i + 1] + 5.0,
            np.full(1, 1.2),
            0.4,
            people[i : i + 1],
            velocity[i : i + 1],
            present[i : i + 1],
            None,
        )
        np.testing.assert_allclose(alone.gap_m[0], result.gap_m[i])
        assert alone.choice[0] == result.choice[i]
    # The gaps are what a plain loop over candidates, steps and people gives.
    i = int(np.argmax(present.sum(axis=1)))
    expected = np.full(c, np.inf)
    for cand in range(c):
        u = np.array([np.cos(result.heading_rad[i, cand]), np.sin(result.heading_rad[i, cand])])
        for k in range(1, config.horizon_steps + 1):
            travel = min(result.speed_mps[i, cand] * 0.4 * k, 5.0 * np.sqrt(2))
            for j in np.nonzero(present[i])[0]:
                other = people[i, j] + 0.4 * k * velocity[i, j]
                gap = np.linalg.norm(xy[i] + travel * u - other) - config.body_radii_m
                expected[cand] = min(expected[cand], gap)
    np.testing.assert_allclose(result.gap_m[i], expected)
    # Nobody around: shapes hold and every move is allowed.
    empty = plan(
        config,
        xy,
        xy + 5.0,
        np.full(n, 1.2),
        0.4,
        np.zeros((n, 0, 2)),
        np.zeros((n, 0, 2)),
        np.zeros((n, 0), bool),
        None,
    )
    assert empty.gap_m.shape == (n, c) and empty.valid.all()


def test_dwa_policy_acts_on_active_episodes_only(head_on: Scene) -> None:
    batch = ReplayBatch(head_on, [1, 2])
    obs = batch.reset()
    policy = DWAPolicy()
    policy.reset(2)
    action = policy.act(obs)
    assert action.heading_deg.shape == action.speed_mps.shape == (2,)
    assert (action.speed_mps > 0).all()
    stopped = type(obs)(**{**obs.__dict__, "active": np.array([True, False])})
    action = policy.act(stopped)
    assert action.speed_mps[1] == 0.0 and action.speed_mps[0] > 0


def test_dwa_is_a_baseline_and_checks_its_config() -> None:
    assert "dwa" in BASELINES
    assert make_baseline("dwa").name == "dwa"
    for bad in (
        dict(heading_offsets_deg=()),
        dict(speed_fractions=(0.0, 1.0)),
        dict(horizon_steps=0),
        dict(clearance_margin_m=float("nan")),
        dict(clearance_cap_m=0.0),
    ):
        with pytest.raises(DeepMotionError, match="DWAConfig"):
            DWAConfig(**bad)
