"""The fast caster (``LidarConfig(caster="fast")``) stays within its stated bound of the exact
one, on both ETH maps and on random maps, and the people are still cast exactly.

The bound (docs/conventions.md, LiDAR): every fast beam is the exact beam of an origin moved
sideways, perpendicular to that beam, onto the centre line of its strip (at most
``STRIP_M / 2`` = 5 mm away), to within the float32 rounding of the table and of the exact
caster; a robot inside a wall disc sees 0 everywhere, as with the exact caster. Measured
against the exact beams from the robot itself: at least 97.5 % of the beams within 1 cm and
99.8 % within 5 cm on the ETH maps' recorded positions.
"""

from __future__ import annotations

import numpy as np
import pytest

from deepmotion.benchmarks.inputs import recorded_rows
from deepmotion.data.obstacles import Discs, ObstacleMap
from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.simulator.beam_table import STRIP_M, BeamTable
from deepmotion.simulator.lidar import (
    LidarConfig,
    beam_table,
    cast_static,
    people_around,
    scan_batch,
    scene_walls,
    simulate_scan,
)
from deepmotion.simulator.raycast import cast_beams

FAST = LidarConfig(caster="fast")
# The float32 rounding allowed between a fast beam and the exact beam of its shifted origin:
# the table's interval ends and the exact caster's offsets are float32 (~2e-6 m at 30 m).
ROUNDING_M = 2e-5


def _exact(walls: Discs, xy: np.ndarray, range_m: float = 30.0, n_beams: int = 360) -> np.ndarray:
    return cast_beams(xy, walls.centres_m, walls.radii_m, None, n_beams, range_m)


def _shifted_origins(table: BeamTable, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every robot moved, for each beam, sideways onto the centre line of its strip: (N,
    n_beams, 2) origins and the (N, n_beams) shifts (m). Beam b runs along the lines of
    direction b % n_lines (opposite beams share them)."""
    line = np.arange(table.n_beams) % table.n_lines
    cos, sin, u_lo = table.cos[line], table.sin[line], table.u_lo_m[line]
    u = xy[:, 1:] * cos - xy[:, :1] * sin
    strip = np.floor((u - u_lo) / table.strip_m)
    shift = u_lo + (strip + 0.5) * table.strip_m - u
    normal = np.stack([-sin, cos], axis=1)  # (n_beams, 2), left of each line
    return xy[:, None, :] + shift[..., None] * normal, shift


def _check_bound(
    walls: Discs, xy: np.ndarray, range_m: float = 30.0, n_beams: int = 360
) -> np.ndarray:
    """Assert the stated bound for robots at ``xy``; return |fast - exact| (N, n_beams), m."""
    config = LidarConfig(n_beams=n_beams, range_m=range_m, caster="fast")
    fast = cast_static(walls, xy, config)
    origins, shift = _shifted_origins(beam_table(walls, n_beams), xy)
    assert np.abs(shift).max() <= STRIP_M / 2 + 1e-9
    moved = _exact(walls, origins.reshape(-1, 2), range_m, n_beams)
    beams = np.arange(n_beams)
    exact_moved = moved.reshape(len(xy), n_beams, n_beams)[:, beams, beams]  # b from origin b
    exact = _exact(walls, xy, range_m, n_beams)
    blind = (exact == 0).all(axis=1)  # robot inside a wall disc: 0 everywhere, both casters
    np.testing.assert_array_equal(fast[blind], 0.0)
    np.testing.assert_allclose(fast[~blind], exact_moved[~blind], rtol=0, atol=ROUNDING_M)
    return np.abs(fast - exact)


@pytest.mark.parametrize("name", ["seq_eth", "seq_hotel"])
def test_fast_beams_are_exact_beams_of_origins_moved_5mm_sideways_on_eth(
    request, name: str
) -> None:
    scene: Scene = request.getfixturevalue(name)
    _, xy, _, _ = recorded_rows(scene, 12, np.random.default_rng(1))
    _check_bound(scene_walls(scene), xy)


@pytest.mark.parametrize("name", ["seq_eth", "seq_hotel"])
def test_fast_scans_lie_within_a_centimetre_of_the_exact_ones_on_eth(request, name: str) -> None:
    scene: Scene = request.getfixturevalue(name)
    _, xy, _, _ = recorded_rows(scene, 256, np.random.default_rng(0))
    walls = scene_walls(scene)
    error = np.abs(cast_static(walls, xy, FAST) - _exact(walls, xy))
    assert np.mean(error <= 0.01) >= 0.975
    assert np.mean(error <= 0.05) >= 0.998


def _random_map(seed: int) -> ObstacleMap:
    """A random map: rectangles and round blobs on a 200 x 240 px image, a random pixel size
    (2-6 cm), rotation and offset, and a slight perspective as in the ETH homographies."""
    rng = np.random.default_rng(seed)
    rows, cols = 200, 240
    occ = np.zeros((rows, cols), bool)
    rr, cc = np.mgrid[:rows, :cols]
    for _ in range(rng.integers(4, 9)):
        r0, c0 = rng.integers(0, rows), rng.integers(0, cols)
        if rng.random() < 0.5:
            occ[r0 : r0 + rng.integers(2, 40), c0 : c0 + rng.integers(2, 40)] = True
        else:
            occ |= (rr - r0) ** 2 + (cc - c0) ** 2 <= rng.integers(2, 20) ** 2
    occ[0, :] = True  # one wall along the image border
    pixel, angle = rng.uniform(0.02, 0.06), rng.uniform(0, 2 * np.pi)
    c, s = np.cos(angle), np.sin(angle)
    homography = np.array(
        [
            [pixel * c, -pixel * s, rng.uniform(-5, 5)],
            [pixel * s, pixel * c, rng.uniform(-5, 5)],
            [rng.uniform(-2e-4, 2e-4), rng.uniform(-2e-4, 2e-4), 1.0],
        ]
    )
    return ObstacleMap(occupied=occ, homography=homography)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_fast_caster_keeps_its_bound_on_random_maps(seed: int) -> None:
    obstacle_map = _random_map(seed)
    walls = obstacle_map.boundary_discs
    rng = np.random.default_rng(seed + 100)
    lo, hi = obstacle_map.world_bounds_m()
    xy = rng.uniform(lo - 2.0, hi + 2.0, (10, 2))  # some beyond the map, some on obstacles
    xy[0] = walls.centres_m[rng.integers(len(walls))]  # on a wall disc: blind
    error = _check_bound(walls, xy, range_m=float(rng.uniform(3.0, 30.0)))
    assert (error[0] == 0).all()
    assert np.mean(error <= 0.05) >= 0.95


def test_people_are_still_cast_exactly(seq_eth) -> None:
    frames, xy, owner, _ = recorded_rows(seq_eth, 64, np.random.default_rng(2))
    walls = scene_walls(seq_eth)
    people_xy, present = people_around(seq_eth, frames, owner)
    assert present.sum() > 100
    scans = scan_batch(walls, xy, people_xy, present, FAST)
    people = cast_beams(xy, people_xy, FAST.person_radius_m, present, 360, FAST.range_m)
    static = cast_static(walls, xy, FAST)
    np.testing.assert_array_equal(scans, np.minimum(static, people))
    exact = scan_batch(walls, xy, people_xy, present, LidarConfig())
    by_people = people < static  # beams a person stops first: as the exact caster, bit for bit
    assert by_people.sum() > 100
    np.testing.assert_array_equal(
        scans[by_people & (people < exact)], exact[by_people & (people < exact)]
    )


def test_without_a_map_the_fast_scans_are_the_exact_ones(synthetic_scene) -> None:
    frames, xy, owner, _ = recorded_rows(synthetic_scene, 32, np.random.default_rng(3))
    walls = Discs(centres_m=np.zeros((0, 2)), radii_m=np.zeros(0))
    people_xy, present = people_around(synthetic_scene, frames, owner)
    np.testing.assert_array_equal(
        scan_batch(walls, xy, people_xy, present, FAST),
        scan_batch(walls, xy, people_xy, present, LidarConfig()),
    )


def test_the_table_is_built_once_per_map_and_blocks_do_not_matter(seq_hotel, monkeypatch) -> None:
    walls = scene_walls(seq_hotel)
    assert beam_table(walls, 360) is beam_table(walls, 360)
    assert beam_table(walls, 90) is not beam_table(walls, 360)
    _, xy, _, _ = recorded_rows(seq_hotel, 100, np.random.default_rng(4))
    whole = cast_static(walls, xy, FAST)
    monkeypatch.setattr("deepmotion.simulator.beam_table.CAST_ROBOTS", 7)
    np.testing.assert_array_equal(cast_static(walls, xy, FAST), whole)


@pytest.mark.parametrize("n_beams", [45, 100])  # odd: no shared rows; even: shared
def test_other_beam_counts_and_ranges_keep_the_bound(seq_hotel, n_beams: int) -> None:
    walls = scene_walls(seq_hotel)
    _, xy, _, _ = recorded_rows(seq_hotel, 20, np.random.default_rng(5))
    assert beam_table(walls, n_beams).paired == (n_beams % 2 == 0)
    error = _check_bound(walls, xy, range_m=6.0, n_beams=n_beams)
    assert error.shape == (20, n_beams) and np.mean(error <= 0.01) >= 0.97


def test_an_unknown_caster_is_refused_in_one_line() -> None:
    with pytest.raises(DeepMotionError, match="caster must be one of exact, fast"):
        LidarConfig(caster="quick")


def test_simulate_scan_takes_the_caster(seq_eth) -> None:
    track = seq_eth.track(seq_eth.people[3])
    frame, xy = int(track.frames[0]), track.xy_m[0]
    exact = simulate_scan(seq_eth, frame, xy, track.person_id)
    fast = simulate_scan(seq_eth, frame, xy, track.person_id, caster="fast")
    walls = scene_walls(seq_eth)
    static = cast_static(walls, xy[None], FAST)[0]
    people_xy, present = people_around(seq_eth, np.array([frame]), np.array([track.person_id]))
    people = cast_beams(xy[None], people_xy, 0.2, present, 360, 30.0)[0]
    np.testing.assert_array_equal(fast, np.minimum(static, people))
    assert np.mean(np.abs(fast - exact) <= 0.01) >= 0.95
