"""The ray caster as it was before it was sped up (commit 4dadf8e), kept verbatim as the
reference that :func:`deepmotion.simulator.raycast.cast_beams` must equal bit for bit."""

from __future__ import annotations

import numpy as np


def reference_cast_beams(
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
