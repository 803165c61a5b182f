"""SPD, DTW, contact events and bootstrap intervals against closed-form cases."""

from __future__ import annotations

import numpy as np
import pytest
from fastdtw import dtw as reference_dtw

from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.metrics import (
    bootstrap_ci,
    dtw,
    proximity_m,
    spd,
    summarize,
)
from deepmotion.simulator.accounting import EpisodeRecord


def line(n: int, *, y: float = 0.0, step: float = 0.5) -> np.ndarray:
    return np.stack([np.arange(n) * step, np.full(n, y)], axis=1)


def test_identical_paths_score_zero() -> None:
    path = np.random.default_rng(0).normal(size=(30, 2))
    assert spd(path, path) == 0.0
    assert dtw(path, path) == 0.0


def test_parallel_path_at_distance_d() -> None:
    n, d = 12, 0.7
    a, b = line(n), line(n, y=d)
    assert spd(a, b) == pytest.approx(n * d**2)
    # Every point is d away from its partner and at least d from any other point: n * d.
    assert dtw(a, b) == pytest.approx(n * d)


def test_spd_holds_the_shorter_path_at_its_last_point() -> None:
    a = line(3)  # (0,0) (0.5,0) (1,0)
    b = line(6)  # ... (2.5, 0)
    # a is held at x = 1 for indices 3..5: squared gaps 0.5^2, 1^2, 1.5^2.
    assert spd(a, b) == pytest.approx(0.25 + 1.0 + 2.25)
    assert spd(b, a) == spd(a, b)


def test_dtw_matches_both_ends_and_can_warp() -> None:
    a = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    b = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 0.0]])
    assert dtw(a, b) == 0.0  # repeated points warp onto the same point at no cost
    assert spd(a, b) > 0
    single = np.array([[3.0, 4.0]])
    assert dtw(single, a) == pytest.approx(5.0 + np.hypot(2, 4) + np.hypot(1, 4))


def test_dtw_equals_fastdtw_exact_on_random_paths() -> None:
    rng = np.random.default_rng(1)
    for _ in range(10):
        a = np.cumsum(rng.normal(size=(int(rng.integers(1, 40)), 2)), axis=0)
        b = np.cumsum(rng.normal(size=(int(rng.integers(1, 40)), 2)), axis=0)
        expected, _ = reference_dtw(a, b, dist=2)
        assert dtw(a, b) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_bad_path_shape_is_a_clear_error() -> None:
    with pytest.raises(DeepMotionError, match=r"\(n, 2\)"):
        spd(np.zeros((3, 3)), np.zeros((3, 2)))
    with pytest.raises(DeepMotionError):
        dtw(np.zeros((0, 2)), np.zeros((3, 2)))


def test_bootstrap_ci_contains_the_mean_and_is_seeded() -> None:
    values = np.random.default_rng(2).exponential(size=200)
    low, high = bootstrap_ci(values, seed=3)
    assert low < values.mean() < high
    assert bootstrap_ci(values, seed=3) == (low, high)
    assert bootstrap_ci(values, seed=4) != (low, high)
    assert bootstrap_ci([2.0], seed=0) == (2.0, 2.0)
    with pytest.raises(DeepMotionError):
        bootstrap_ci([1.0, np.inf])


def record(contacts: int, min_gap: float, end: str = "goal", close: int = 0) -> EpisodeRecord:
    path = line(4)
    return EpisodeRecord(
        "s", 1, path, path.copy(), contacts, 0, min_gap, end, 3, close_contacts=close
    )


def test_proximity_is_zero_after_a_collision_and_inf_without_people_is_left_out() -> None:
    assert proximity_m(record(1, 0.3)) == 0.0
    assert proximity_m(record(0, 0.3)) == 0.3
    summary = summarize([record(0, 0.4), record(0, float("inf"), "timeout"), record(2, 0.0)])
    assert summary["proximity"] == pytest.approx(0.2)
    assert summary["proximity_n"] == 2
    assert summary["n"] == 3
    assert summary["target"] == pytest.approx(2 / 3)
    assert summary["collisions"] == pytest.approx(2 / 3)
    assert set(summary["ci95"]) >= {"spd", "dtw", "proximity", "collisions", "target"}
