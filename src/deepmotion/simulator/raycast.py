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

# (robot, disc) pairs per block of the dense stage: its float32 arrays stay within the CPU's
# cache (~128 KiB each) instead of streaming megabytes through memory on every operation.
BLOCK_PAIRS = 1 << 15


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

    Robots are cast in blocks of about :data:`BLOCK_PAIRS` (robot, disc) pairs. Every value is
    computed by the same element-wise float32 / float64 operations whatever the blocking, and
    only for the pairs that can hit a beam, so the scans do not depend on it (bit for bit).
    """
    origin_m = np.asarray(origin_m, dtype=np.float64)
    n = origin_m.shape[0]
    out = np.full((n, n_beams), float(range_m))
    centres_m = np.asarray(centres_m, dtype=np.float64)
    if centres_m.size == 0 or n == 0:
        return out
    shared = centres_m.ndim == 2
    k = centres_m.shape[-2]
    rows = max(1, BLOCK_PAIRS // k)
    # Contiguous x and y columns (a shared map's once, not once per block), and the radii as
    # one contiguous float32 block of rows when they are the same for every robot.
    cx = np.ascontiguousarray(centres_m[..., 0])
    cy = np.ascontiguousarray(centres_m[..., 1])
    radii32 = np.asarray(radii_m, dtype=np.float32)
    per_robot = radii32.ndim == 2
    if per_robot:
        radii = np.ascontiguousarray(np.broadcast_to(radii32, (n, k)))
    else:
        radii = np.ascontiguousarray(np.broadcast_to(radii32, (min(rows, n), k)))
    flat = out.reshape(-1)
    wide: list[tuple[np.ndarray, ...]] = []
    for lo in range(0, n, rows):
        sl = slice(lo, lo + rows)
        origins = origin_m[sl]
        block = _cast_block(
            flat[lo * n_beams : (lo + len(origins)) * n_beams],
            n_beams,
            origins,
            cx if shared else cx[sl],
            cy if shared else cy[sl],
            radii[sl] if per_robot else radii[: len(origins)],
            None if present is None else present[sl],
            float(range_m),
        )
        if block is not None:
            wide.append((block[0] + lo * n_beams, *block[1:]))
    if wide:  # pairs covering several beams, all blocks at once: their 2nd, 3rd, ... beams
        target, beam, d, r, theta, count = (
            np.concatenate(parts) for parts in zip(*wide, strict=True)
        )
        extra = count - 1
        pair = np.repeat(np.arange(len(extra)), extra)
        step = np.arange(1, len(pair) + 1) - np.repeat(np.cumsum(extra) - extra, extra)
        beams_per_rad = np.float32(n_beams / (2 * np.pi))
        _splat(
            flat,
            target[pair],
            beam[pair] + step,
            d[pair],
            r[pair],
            theta[pair],
            beams_per_rad,
            n_beams,
        )
    return out


def _cast_block(
    flat: np.ndarray,
    n_beams: int,
    origin_m: np.ndarray,
    cx: np.ndarray,
    cy: np.ndarray,
    radii: np.ndarray,
    present: np.ndarray | None,
    range_m: float,
) -> tuple[np.ndarray, ...] | None:
    """Cast one block of M robots into ``flat`` (M * n_beams), in place: origins (M, 2) metres,
    disc centres ``cx``/``cy`` (K,) or (M, K) metres, float32 radii (M, K) metres.

    Only the first beam of each (robot, disc) pair is cast here; the pairs that cover more
    beams are returned (``flat`` index of the robot's beam 0, first beam, distance, radius,
    bearing, beam count) for :func:`cast_beams` to cast their other beams, or None if none.
    """
    m, k = radii.shape
    # Dense (robot, disc) stage in float32: offsets, distance, bearing and angular half-width.
    dx = np.empty((m, k), np.float32)
    dy = np.empty((m, k), np.float32)
    np.subtract(cx, origin_m[:, :1], out=dx, casting="same_kind")  # float64, rounded once
    np.subtract(cy, origin_m[:, 1:], out=dy, casting="same_kind")
    dist = np.hypot(dx, dy)
    usable = dist - radii < range_m
    if present is not None:
        usable &= present
    within = dist <= radii  # the robot's centre inside a disc (rare): it sees 0 everywhere
    blinded = None
    if within.any():
        within &= usable
        usable &= ~within
        blinded = within.any(axis=1)
    dist, radii, dx, dy = dist.reshape(-1), radii.reshape(-1), dx.reshape(-1), dy.reshape(-1)
    usable = usable.reshape(-1)
    cand = None
    if np.count_nonzero(usable) < 0.75 * len(usable):  # short range: only the usable pairs
        cand = np.flatnonzero(usable)
        dist, radii, dx, dy = dist[cand], radii[cand], dx[cand], dy[cand]
    beams_per_rad = np.float32(n_beams / (2 * np.pi))
    theta_b = np.arctan2(dy, dx)
    theta_b *= beams_per_rad  # bearing in beam units
    sine = radii / np.maximum(dist, 1e-9)
    np.minimum(sine, 1.0, out=sine)
    half_b = np.arcsin(sine)
    half_b *= beams_per_rad
    first = theta_b - half_b
    np.ceil(first, out=first)
    last = theta_b + half_b
    np.floor(last, out=last)
    # A pair covers beams first..last, integers: none if last < first.
    covers = last >= first
    if cand is None:
        covers &= usable
    hit = np.flatnonzero(covers)
    # Sparse stage in float64: one row per (robot, disc, covered beam).
    beam = first[hit]
    count = (last[hit] - beam + 1).astype(np.int64)
    beam = beam.astype(np.int64)
    d = dist[hit].astype(np.float64)
    r = radii[hit].astype(np.float64)
    theta = theta_b[hit].astype(np.float64) / beams_per_rad
    target = (hit if cand is None else cand[hit]) // k * n_beams  # the robot's beam 0
    _splat(flat, target, beam, d, r, theta, beams_per_rad, n_beams)
    if blinded is not None:
        flat.reshape(m, n_beams)[blinded] = 0.0
    wide = np.flatnonzero(count > 1)
    if len(wide) == 0:
        return None
    return target[wide], beam[wide], d[wide], r[wide], theta[wide], count[wide]


def _splat(
    flat: np.ndarray,
    target: np.ndarray,
    beam: np.ndarray,
    d: np.ndarray,
    r: np.ndarray,
    theta: np.ndarray,
    beams_per_rad: np.float32,
    n_beams: int,
) -> None:
    """Scatter-min the exact ray-disc entry distances (m) of beams ``beam`` (any integer, taken
    modulo ``n_beams``) into ``flat`` at ``target + beam % n_beams``; discs at distance ``d``
    (m), radius ``r`` (m) and bearing ``theta`` (rad)."""
    delta = beam / beams_per_rad - theta
    perp = d * np.sin(delta)
    entry = d * np.cos(delta) - np.sqrt(np.maximum(r**2 - perp**2, 0.0))
    np.maximum(entry, 0.0, out=entry)
    np.minimum.at(flat, target + beam % n_beams, entry)


def near_discs(discs: Discs, xy_m: np.ndarray, reach_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Every (disc, point) index pair, as two (K,) int64 arrays, of the ``discs`` whose centre
    lies within ``reach_m`` of a point of ``xy_m`` (N, 2) (the discs' k-d tree)."""
    candidates = discs.tree.query_ball_point(xy_m, reach_m)
    lengths = np.fromiter((len(c) for c in candidates), dtype=np.int64, count=len(candidates))
    if lengths.sum() == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    disc = np.concatenate([np.asarray(c, dtype=np.int64) for c in candidates])
    return disc, np.repeat(np.arange(len(candidates)), lengths)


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
    disc, robot = near_discs(discs, origin_m, float(limit.max()) + float(discs.radii_m.max()))
    if len(disc) == 0:
        return limit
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
