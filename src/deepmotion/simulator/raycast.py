"""Ray casting against discs: the people, and the static map seen as one disc per wall pixel.

The static map's discs are :attr:`deepmotion.data.obstacles.ObstacleMap.boundary_discs` (one
per boundary obstacle pixel, reaching its farthest corner, so a hit is exact to within one
pixel). People are discs of their body radius.

Beams are cast by splatting: for each (robot, disc) pair, the beams inside the disc's angular
extent are found in closed form and each gets the exact ray-disc entry distance; a scatter-min
keeps the nearest. There is no Python loop over beams, robots or discs.
"""

from __future__ import annotations

import numpy as np

from deepmotion.data.obstacles import Discs


def cast_beams(
    origin_m: np.ndarray,
    centres_m: np.ndarray,
    radii_m: np.ndarray | float,
    present: np.ndarray | None,
    n_beams: int,
    range_m: float,
) -> np.ndarray:
    """Distance along each of ``n_beams`` world-frame beams to the first disc, capped at range.

    ``origin_m`` (N, 2); ``centres_m`` (N, K, 2) or (K, 2) shared by all robots; ``radii_m``
    scalar, (K,) or (N, K); ``present`` (N, K) or None (all present). Beam ``b`` points at
    ``b * 360 / n_beams`` degrees. A robot whose centre lies inside a disc sees 0 on every beam.
    Returns (N, n_beams).
    """
    origin_m = np.asarray(origin_m, dtype=np.float64)
    n = origin_m.shape[0]
    out = np.full((n, n_beams), float(range_m))
    centres_m = np.asarray(centres_m, dtype=np.float64)
    if centres_m.size == 0 or n == 0:
        return out
    # Dense (robot, disc) stage in float32: offsets, distance, bearing and angular half-width.
    centres = centres_m if centres_m.ndim == 3 else centres_m[None]
    dx = (centres[..., 0] - origin_m[:, :1]).astype(np.float32)
    dy = (centres[..., 1] - origin_m[:, 1:]).astype(np.float32)
    k = dx.shape[1]
    radii = np.broadcast_to(np.asarray(radii_m, dtype=np.float32), (n, k))
    dist = np.hypot(dx, dy)
    usable = dist - radii < range_m
    if present is not None:
        usable &= present
    inside = usable & (dist <= radii)
    usable &= ~inside
    beams_per_rad = np.float32(n_beams / (2 * np.pi))
    theta_b = np.arctan2(dy, dx) * beams_per_rad  # bearing in beam units
    half_b = np.arcsin(np.minimum(radii / np.maximum(dist, 1e-9), 1.0)) * beams_per_rad
    first = np.ceil(theta_b - half_b)
    count = np.where(usable, np.floor(theta_b + half_b) - first + 1, 0).astype(np.int32)
    # Sparse stage: one row per (robot, disc, covered beam), built without a Python loop.
    robot_idx, disc_idx = np.nonzero(count > 0)
    count = count[robot_idx, disc_idx].astype(np.int64)
    pair = np.repeat(np.arange(len(count)), count)
    beam = first[robot_idx, disc_idx].astype(np.int64)[pair]
    beam += np.arange(len(pair)) - np.repeat(np.cumsum(count) - count, count)
    d = dist[robot_idx, disc_idx].astype(np.float64)[pair]
    r = radii[robot_idx, disc_idx].astype(np.float64)[pair]
    theta = theta_b[robot_idx, disc_idx].astype(np.float64)[pair] / beams_per_rad
    delta = beam / beams_per_rad - theta
    perp = d * np.sin(delta)
    entry = d * np.cos(delta) - np.sqrt(np.maximum(r**2 - perp**2, 0.0))
    flat = out.reshape(-1)
    np.minimum.at(flat, robot_idx[pair] * n_beams + beam % n_beams, np.maximum(entry, 0.0))
    out[inside.any(axis=1)] = 0.0
    return out


def cast_rays(
    origin_m: np.ndarray,
    direction: np.ndarray,
    discs: Discs,
    max_range_m: np.ndarray | float,
) -> np.ndarray:
    """Distance along one arbitrary ray per robot to the first static disc, capped at range.

    ``origin_m`` (N, 2), ``direction`` (N, 2) unit vectors, ``max_range_m`` scalar or (N,).
    Discs that already contain the origin are ignored (the ray starts inside them).
    """
    origin_m = np.asarray(origin_m, dtype=np.float64)
    n = origin_m.shape[0]
    limit = np.broadcast_to(np.asarray(max_range_m, dtype=np.float64), (n,)).copy()
    if len(discs) == 0 or n == 0:
        return limit
    # Only discs within reach of each ray can stop it: ask the k-d tree for them.
    reach = float(limit.max()) + float(discs.radii_m.max())
    candidates = discs.tree.query_ball_point(origin_m, reach)
    lengths = np.fromiter((len(c) for c in candidates), dtype=np.int64, count=n)
    if lengths.sum() == 0:
        return limit
    disc = np.concatenate([np.asarray(c, dtype=np.int64) for c in candidates])
    robot = np.repeat(np.arange(n), lengths)
    rel = discs.centres_m[disc] - origin_m[robot]
    proj = np.sum(rel * direction[robot], axis=1)
    dist2 = np.sum(rel**2, axis=1)
    r2 = discs.radii_m[disc] ** 2
    perp2 = dist2 - proj**2
    hits = (perp2 <= r2) & (proj > 0) & (dist2 > r2)
    entry = np.where(hits, proj - np.sqrt(np.maximum(r2 - perp2, 0.0)), np.inf)
    result = limit.copy()
    np.minimum.at(result, robot, entry)
    return result
