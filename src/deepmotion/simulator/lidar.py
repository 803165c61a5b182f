"""The simulated 360-beam LiDAR: world-frame beams, raw metres, static map (if the scene has
one) plus person discs. The static map is cast exactly (the default) or, with
``LidarConfig(caster="fast")``, looked up in its :mod:`~deepmotion.simulator.beam_table`
(built once per map); the people are always cast exactly."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepmotion.data.obstacles import Discs
from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.simulator.beam_table import BeamTable, build_beam_table
from deepmotion.simulator.constants import LIDAR_CASTERS, LIDAR_RANGE_M
from deepmotion.simulator.raycast import cast_beams, near_discs

# The longest LiDAR range accepted, metres (scans are float32; a longer range means nothing).
MAX_RANGE_M = 1e4


@dataclass(frozen=True)
class LidarConfig:
    """Beam ``k`` points at ``k * 360 / n_beams`` degrees counter-clockwise from +x (world).

    ``range_m`` caps every return; values are raw metres, never divided by the range.
    ``person_radius_m`` is the radius of the disc each person presents to the beams.
    ``caster`` casts the static map: ``"exact"`` (every beam against every wall disc) or
    ``"fast"`` (the map's :class:`~deepmotion.simulator.beam_table.BeamTable`, built once per
    map: each beam is the exact one from an origin moved at most 5 mm sideways); people are
    always cast exactly.
    """

    n_beams: int = 360
    range_m: float = LIDAR_RANGE_M
    person_radius_m: float = 0.2
    caster: str = "exact"

    def __post_init__(self) -> None:
        # ``not (a <= x <= b)`` is also True for NaN.
        if (
            self.n_beams <= 0
            or not 0 < self.range_m <= MAX_RANGE_M
            or not 0 <= self.person_radius_m <= MAX_RANGE_M
        ):
            raise DeepMotionError(
                f"LidarConfig needs n_beams > 0, 0 < range_m <= {MAX_RANGE_M:g} m and "
                f"0 <= person_radius_m <= {MAX_RANGE_M:g} m, got {self}"
            )
        if self.caster not in LIDAR_CASTERS:
            raise DeepMotionError(
                f"LidarConfig.caster must be one of {', '.join(LIDAR_CASTERS)}, got {self.caster!r}"
            )


# A return within this distance (m) of the map's own return along the same beam is the map's.
MAP_RETURN_TOLERANCE_M = 0.05


def beam_directions(n_beams: int = 360) -> np.ndarray:
    """Unit vectors (n_beams, 2) of the beams in the world frame."""
    angles = np.deg2rad(np.arange(n_beams) * (360.0 / n_beams))
    return np.stack([np.cos(angles), np.sin(angles)], axis=1)


def scene_walls(scene: Scene) -> Discs:
    """The scene's static map as wall discs (built once per map, on first use); none for a
    scene without a map, whose scans see people only."""
    return scene.obstacle_map.boundary_discs


def beam_table(walls: Discs, n_beams: int) -> BeamTable:
    """The fast caster's table of ``walls`` for ``n_beams`` beams, built on first use and kept
    with the walls (so once per map: a scene's walls are built once)."""
    return walls.derived(("beam_table", n_beams), lambda d: build_beam_table(d, n_beams))


def cast_static(walls: Discs, xy_m: np.ndarray, config: LidarConfig) -> np.ndarray:
    """Scans (N, n_beams) of the static map alone from ``xy_m`` (N, 2), by ``config.caster``."""
    if config.caster == "exact" or len(walls) == 0:
        return cast_beams(
            xy_m, walls.centres_m, walls.radii_m, None, config.n_beams, config.range_m
        )
    scans = beam_table(walls, config.n_beams).cast(xy_m, config.range_m)
    scans[inside_a_disc(walls, xy_m)] = 0.0  # as the exact caster: 0 on every beam
    return scans


def inside_a_disc(walls: Discs, xy_m: np.ndarray) -> np.ndarray:
    """(N,) True where the point ``xy_m`` (N, 2) lies in one of the ``walls`` (k-d tree)."""
    disc, robot = near_discs(walls, xy_m, float(walls.radii_m.max()))
    inside = np.zeros(len(xy_m), dtype=bool)
    gap = np.hypot(*(walls.centres_m[disc] - xy_m[robot]).T)
    inside[robot[gap <= walls.radii_m[disc]]] = True
    return inside


def without_map_returns(scans_m: np.ndarray, map_scans_m: np.ndarray, range_m: float) -> np.ndarray:
    """``scans_m`` with the returns the static map explains read as "nothing within range":
    a return within :data:`MAP_RETURN_TOLERANCE_M` of the map's own return along the same beam
    (``map_scans_m``, the map alone cast from the same place), or beyond it, is the map's.
    The people in front of a wall are kept."""
    out = np.array(scans_m, copy=True)
    out[out >= map_scans_m - MAP_RETURN_TOLERANCE_M] = range_m
    return out


def scan_batch(
    walls: Discs,
    xy_m: np.ndarray,
    people_xy_m: np.ndarray,
    people_present: np.ndarray,
    config: LidarConfig,
    *,
    chunk: int = 512,
    known_map: bool = False,
) -> np.ndarray:
    """Scans (N, n_beams) from robots at ``xy_m`` (N, 2) among discs ``people_xy_m`` (N, P, 2).

    With ``known_map``, the returns the map explains are taken out (:func:`without_map_returns`:
    what a robot that knows its map is left with). Robots are processed in chunks of ``chunk``
    to bound memory on large batches.
    """
    xy_m = np.asarray(xy_m, dtype=np.float64)
    out = np.empty((len(xy_m), config.n_beams))
    for lo in range(0, len(xy_m), chunk):
        sl = slice(lo, lo + chunk)
        static = cast_static(walls, xy_m[sl], config)
        people = cast_beams(
            xy_m[sl],
            people_xy_m[sl],
            config.person_radius_m,
            people_present[sl],
            config.n_beams,
            config.range_m,
        )
        out[sl] = np.minimum(static, people)
        if known_map and len(walls):
            out[sl] = without_map_returns(out[sl], static, config.range_m)
    return out


def people_around(
    scene: Scene, frames: np.ndarray, exclude: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, P, 2) and presence (N, P) of everyone at ``frames`` except ``exclude``."""
    ids, xy = scene.frame_table.lookup(frames)
    present = (ids >= 0) & (ids != np.asarray(exclude)[:, None])
    return xy, present


def simulate_scan(
    scene: Scene,
    frame: int | np.ndarray,
    xy: np.ndarray,
    exclude: int | np.ndarray | None = None,
    range_m: float = LIDAR_RANGE_M,
    *,
    n_beams: int = 360,
    person_radius_m: float = 0.2,
    caster: str = "exact",
) -> np.ndarray:
    """Simulate LiDAR scans in ``scene`` at dataset frame ``frame``.

    ``xy`` is (2,) or (N, 2) world positions in metres; ``frame`` a frame number (or (N,) of
    them); ``exclude`` a person id (or (N,) ids) left out of the scan, typically the person the
    robot replaces. Returns (n_beams,) or (N, n_beams) distances in metres, beam ``k`` at ``k``
    degrees counter-clockwise from world +x, capped at ``range_m``. ``caster`` casts the
    static map (:class:`LidarConfig`: ``"exact"`` or ``"fast"``).
    """
    xy = np.asarray(xy, dtype=np.float64)
    single = xy.ndim == 1
    xy2 = xy.reshape(-1, 2)
    if xy2.shape[1] != 2 or not np.isfinite(xy2).all():
        raise DeepMotionError(
            f"simulate_scan: expected finite xy of shape (2,) or (N, 2), got {xy.shape}"
        )
    n = xy2.shape[0]
    frames = np.broadcast_to(np.asarray(frame, dtype=np.int64), (n,))
    excl = np.broadcast_to(np.asarray(-1 if exclude is None else exclude, dtype=np.int64), (n,))
    config = LidarConfig(
        n_beams=n_beams, range_m=range_m, person_radius_m=person_radius_m, caster=caster
    )
    people_xy, present = people_around(scene, frames, excl)
    scans = scan_batch(scene_walls(scene), xy2, people_xy, present, config)
    return scans[0] if single else scans
