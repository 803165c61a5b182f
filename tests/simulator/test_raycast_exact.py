"""The blocked ray caster gives the scans of the reference implementation bit for bit.

Every figure of the project depends on the scans, so :func:`cast_beams` must not change a
single float: these compare its output with the verbatim original
(:mod:`tests.simulator.raycast_reference`) on random scenes, the synthetic scene and ETH.
"""

from __future__ import annotations

import numpy as np
import pytest

from deepmotion.simulator import raycast
from deepmotion.simulator.lidar import LidarConfig, people_around, scan_batch, scene_walls
from deepmotion.simulator.raycast import cast_beams
from tests.simulator.raycast_reference import reference_cast_beams


def _same_bits(a: np.ndarray, b: np.ndarray) -> None:
    assert a.shape == b.shape and a.dtype == b.dtype
    np.testing.assert_array_equal(a.view(np.uint64), b.view(np.uint64))


def _random_case(rng: np.random.Generator, n: int, k: int, shared: bool):
    """Robots among discs on a 20 m square, some robots inside or touching a disc."""
    origin = rng.uniform(0.0, 20.0, (n, 2))
    shape = (k, 2) if shared else (n, k, 2)
    centres = rng.uniform(-2.0, 22.0, shape)
    radii = rng.uniform(0.0, 0.6, k if shared else (n, k))
    inside = rng.random(n) < 0.1  # a few robots sit on a disc's centre or edge
    for i in np.flatnonzero(inside):
        j = rng.integers(k)
        at = centres[j] if shared else centres[i, j]
        r = radii[j] if shared else radii[i, j]
        origin[i] = at + r * rng.choice([0.0, 0.999, 1.0, 1.001]) * np.array([1.0, 0.0])
    return origin, centres, radii


@pytest.mark.parametrize("block_pairs", [7, 1000, raycast.BLOCK_PAIRS])
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.slow
def test_shared_discs_match_the_reference(monkeypatch, block_pairs: int, seed: int) -> None:
    monkeypatch.setattr(raycast, "BLOCK_PAIRS", block_pairs)
    rng = np.random.default_rng(seed)
    origin, centres, radii = _random_case(rng, 40, 300, shared=True)
    for n_beams, range_m in ((360, 30.0), (360, 6.0), (360, 7.3), (100, 4.0), (720, 12.5)):
        _same_bits(
            cast_beams(origin, centres, radii, None, n_beams, range_m),
            reference_cast_beams(origin, centres, radii, None, n_beams, range_m),
        )


@pytest.mark.parametrize("block_pairs", [5, 200, raycast.BLOCK_PAIRS])
@pytest.mark.parametrize("seed", [3, 4])
def test_per_robot_discs_with_presence_match_the_reference(
    monkeypatch, block_pairs: int, seed: int
) -> None:
    monkeypatch.setattr(raycast, "BLOCK_PAIRS", block_pairs)
    rng = np.random.default_rng(seed)
    origin, centres, radii = _random_case(rng, 50, 30, shared=False)
    present = rng.random((50, 30)) < 0.7
    for radius in (0.2, 0.0, radii):
        for range_m in (30.0, 3.0):
            _same_bits(
                cast_beams(origin, centres, radius, present, 360, range_m),
                reference_cast_beams(origin, centres, radius, present, 360, range_m),
            )


def test_edge_cases_match_the_reference() -> None:
    origin = np.array([[0.0, 0.0], [1.0, 1.0]])
    for centres, radii in (
        (np.zeros((0, 2)), np.zeros(0)),  # no disc
        (np.array([[0.0, 0.0]]), np.array([0.0])),  # a zero disc on the robot
        (np.array([[5.0, 0.0]]), np.array([0.0])),  # a zero disc exactly on beam 0
        (np.array([[1.0, 0.0]]), np.array([0.999])),  # nearly touching: a 90-degree disc
        (np.array([[40.0, 0.0]]), np.array([0.5])),  # out of range
    ):
        _same_bits(
            cast_beams(origin, centres, radii, None, 360, 30.0),
            reference_cast_beams(origin, centres, radii, None, 360, 30.0),
        )
    _same_bits(
        cast_beams(np.zeros((0, 2)), np.ones((3, 2)), 0.1, None, 360, 30.0),
        reference_cast_beams(np.zeros((0, 2)), np.ones((3, 2)), 0.1, None, 360, 30.0),
    )


def _reference_scans(walls, xy, people_xy, present, config: LidarConfig) -> np.ndarray:
    static = reference_cast_beams(
        xy, walls.centres_m, walls.radii_m, None, config.n_beams, config.range_m
    )
    people = reference_cast_beams(
        xy, people_xy, config.person_radius_m, present, config.n_beams, config.range_m
    )
    return np.minimum(static, people)


def _recorded_positions(scene, n: int, seed: int = 0):
    """``n`` random annotated (position, frame, person) rows, as ``bench lidar`` draws them."""
    tracks = [scene.track(p) for p in scene.people]
    frames = np.concatenate([t.frames for t in tracks])
    xy = np.concatenate([t.xy_m for t in tracks])
    owner = np.concatenate([np.full(len(t), t.person_id) for t in tracks])
    rows = np.random.default_rng(seed).choice(len(frames), size=n, replace=len(frames) < n)
    people_xy, present = people_around(scene, frames[rows], owner[rows])
    return xy[rows], people_xy, present


@pytest.mark.parametrize("range_m", [30.0, 6.0])
@pytest.mark.slow
def test_synthetic_scene_scans_match_the_reference(synthetic_scene, range_m: float) -> None:
    xy, people_xy, present = _recorded_positions(synthetic_scene, 300)
    config = LidarConfig(range_m=range_m)
    walls = scene_walls(synthetic_scene)
    _same_bits(
        scan_batch(walls, xy, people_xy, present, config),
        _reference_scans(walls, xy, people_xy, present, config),
    )


@pytest.mark.realdata
@pytest.mark.parametrize("range_m", [30.0, 6.0])
def test_eth_scans_match_the_reference(seq_eth, seq_hotel, range_m: float) -> None:
    config = LidarConfig(range_m=range_m)
    for scene in (seq_eth, seq_hotel):
        xy, people_xy, present = _recorded_positions(scene, 256)
        walls = scene_walls(scene)
        _same_bits(
            scan_batch(walls, xy, people_xy, present, config),
            _reference_scans(walls, xy, people_xy, present, config),
        )
