"""The static map cast once per map: a directional table of the wall intervals along each beam.

The fast LiDAR caster (``LidarConfig(caster="fast")``) looks the static map up in a
:class:`BeamTable` instead of casting every beam against every wall disc. For each of the
``n_beams`` beam directions the plane is cut into strips of width :data:`STRIP_M` parallel to
the beam; along the centre line of each strip the wall discs (the map's boundary discs) are
exact chords, merged into disjoint sorted intervals. A beam from a robot looks up the strip
its origin lies in and the first interval ending ahead of it (a binary search): the distance
to that interval's start, 0 if the origin is inside it.

Bound: every fast beam is the exact beam (the exact caster's ray-disc entry distance, to
float32 rounding of the stored interval ends, a few micrometres) of an origin moved sideways,
perpendicular to that beam, by at most ``STRIP_M / 2`` (5 mm); a robot whose centre lies in a
wall disc sees 0 on every beam, as with the exact caster. Where a beam meets a wall at
incidence ``a`` from the surface normal this moves the return by about ``5 mm * tan(a)``; a
beam that grazes a wall's edge within 5 mm may pass it (or stop at it) where the exact one
does not. This is the order of the map's own resolution (a wall disc reaches one pixel,
2-4 cm on the ETH maps, beyond its pixel). The same structure in the spirit of range_libc's
CDDT (compressed directional distance transform), but exact along the beam and with the
beams' own directions (no angle discretisation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepmotion.data.obstacles import Discs

# Width (m) of the strips parallel to each beam: the sideways shift of a fast beam's origin
# is at most half of it.
STRIP_M = 0.01
# Beam directions handled together while the table is built (bounds its peak memory).
BUILD_DIRECTIONS = 30
# Intervals of each row kept side by side in one record (``BeamTable.first_intervals``): the
# beams whose answer lies further (about 1 in 70 on the ETH maps) search the row's full list.
FIRST_INTERVALS = 4
# Robots looked up together by BeamTable.cast.
CAST_ROBOTS = 64


@dataclass(frozen=True, eq=False)
class BeamTable:
    """Wall intervals along the centre lines of the strips of every beam direction.

    Row ``b * (n_strips + 2) + j + 1`` is strip ``j`` of beam ``b`` (centre line at sideways
    coordinate ``u_lo_m[b] + (j + 0.5) * strip_m``; rows ``j = -1`` and ``j = n_strips``
    stand for everything beyond the map and stay empty); its intervals are
    ``starts_m[row_start[row] : row_start[row + 1]]`` to the same ``ends_m``, along-beam
    coordinates (m), sorted and disjoint. ``first_intervals[row]`` holds the row's first
    :data:`FIRST_INTERVALS` (start, end) pairs, padded with +inf.
    """

    n_beams: int
    strip_m: float
    n_strips: int
    cos: np.ndarray  # (n_beams,) beam directions, as beam_directions gives them
    sin: np.ndarray
    u_lo_m: np.ndarray  # (n_beams,) sideways coordinate of each direction's first strip edge
    row_start: np.ndarray  # (n_beams * n_strips + 1,) int32
    starts_m: np.ndarray  # (M,) float32
    ends_m: np.ndarray  # (M,) float32
    first_intervals: np.ndarray  # (rows, FIRST_INTERVALS, 2) float32
    search_steps: int  # binary search iterations: enough for the longest row

    @property
    def nbytes(self) -> int:
        """Memory held by the table (bytes)."""
        arrays = (self.row_start, self.starts_m, self.ends_m, self.first_intervals)
        return int(sum(a.nbytes for a in arrays))

    def cast(self, origin_m: np.ndarray, range_m: float) -> np.ndarray:
        """(N, n_beams) distances (m) from ``origin_m`` (N, 2) to the walls along every beam,
        capped at ``range_m`` (a robot inside a wall disc is not handled here).

        Robots are looked up in blocks of :data:`CAST_ROBOTS`, whose temporaries stay in the
        CPU's cache; the result does not depend on the blocking."""
        origin_m = np.asarray(origin_m, dtype=np.float64)
        out = np.empty((len(origin_m), self.n_beams))
        flat = out.reshape(-1)
        deep = []  # (flat index, row, along-beam coordinate) of the beams to search further
        for lo in range(0, len(origin_m), CAST_ROBOTS):
            block = origin_m[lo : lo + CAST_ROBOTS]
            at, rows, v = self._cast_block(block, out[lo : lo + CAST_ROBOTS])
            deep.append((at + lo * self.n_beams, rows, v))
        at, rows, v = (np.concatenate(parts) for parts in zip(*deep, strict=True))
        if len(at):
            start = self._search(rows, v) - v
            flat[at] = np.maximum(start, 0.0)
        np.minimum(out, range_m, out=out)  # inf (no interval ahead) becomes the range
        return out

    def _cast_block(
        self, origin_m: np.ndarray, out: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distances (m, inf where no wall is ahead) from ``origin_m`` (M, 2) into ``out``
        (M, n_beams) from each row's first intervals; returns the beams whose answer lies
        further on: their flat indices into ``out``, rows and along-beam coordinates."""
        x, y = origin_m[:, :1], origin_m[:, 1:]
        u = y * self.cos  # (M, n_beams) sideways coordinate, in strips from the first row
        u -= x * self.sin
        u -= self.u_lo_m
        u *= 1.0 / self.strip_m
        u += 1.0  # row 0 of each direction: before its first strip
        np.clip(u, 0.0, self.n_strips + 1.5, out=u)  # >= 0, so truncation is floor
        rows = u.astype(np.intp).reshape(-1)
        rows += np.tile(self._row_offsets, len(origin_m))
        v = x * self.cos  # along the beam
        v += y * self.sin
        v = v.reshape(-1)
        # The first FIRST_INTERVALS intervals of every row, padded with +inf: one record each.
        first = np.take(self.first_intervals, rows, axis=0).reshape(-1, 2 * FIRST_INTERVALS)
        behind = np.zeros(len(v), np.intp)  # how many of them end behind the robot
        for k in range(FIRST_INTERVALS):
            behind += first[:, 2 * k + 1] <= v
        pick = np.minimum(behind, FIRST_INTERVALS - 1)
        pick *= 2
        pick += np.arange(0, first.size, 2 * FIRST_INTERVALS)
        start = np.take(first, pick).astype(np.float64)
        start -= v
        np.maximum(start, 0.0, out=out.reshape(-1))
        at = np.flatnonzero(behind == FIRST_INTERVALS)  # the answer lies further on
        return at, rows[at], v[at]

    @property
    def _row_offsets(self) -> np.ndarray:
        return np.arange(self.n_beams) * (self.n_strips + 2)

    def _search(self, rows: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Start (m, inf if none) of the first interval of ``rows`` ending beyond ``v``, for
        rows whose first FIRST_INTERVALS intervals all end behind it (binary search)."""
        lo = self.row_start[rows].astype(np.int64) + FIRST_INTERVALS
        end = self.row_start[rows + 1].astype(np.int64)
        hi = end.copy()
        for _ in range(self.search_steps):
            mid = (lo + hi) >> 1
            ahead = (mid < hi) & (self.ends_m[np.minimum(mid, len(self.ends_m) - 1)] > v)
            hi = np.where(ahead, mid, hi)
            lo = np.where(ahead, lo, np.minimum(mid + 1, hi))
        found = lo < end
        out = np.full(len(rows), np.inf)
        out[found] = self.starts_m[lo[found]]
        return out


def build_beam_table(discs: Discs, n_beams: int, strip_m: float = STRIP_M) -> BeamTable:
    """The :class:`BeamTable` of ``discs`` for ``n_beams`` beams (built once per map)."""
    angles = np.deg2rad(np.arange(n_beams) * (360.0 / n_beams))  # as beam_directions
    cos, sin = np.cos(angles), np.sin(angles)
    cx, cy, r = discs.centres_m[:, 0], discs.centres_m[:, 1], discs.radii_m
    n_strips, u_lo = 0, np.zeros(n_beams)
    if len(r):
        u = np.outer(cos, cy) - np.outer(sin, cx)  # (n_beams, K)
        u_lo = (u - r).min(axis=1) - strip_m
        n_strips = int(np.ceil(((u + r).max(axis=1) - u_lo).max() / strip_m)) + 1
    stride = n_strips + 2
    counts = np.zeros(n_beams * stride, np.int64)
    rows, starts, ends = [], [], []
    for b0 in range(0, n_beams if len(r) else 0, BUILD_DIRECTIONS):
        beams = np.arange(b0, min(b0 + BUILD_DIRECTIONS, n_beams))
        row, start, end = _direction_intervals(
            (cx, cy, r), cos[beams], sin[beams], u_lo[beams], strip_m, stride
        )
        rows.append(row + b0 * stride)
        starts.append(start)
        ends.append(end)
    row = np.concatenate(rows) if rows else np.zeros(0, np.int64)
    counts += np.bincount(row, minlength=len(counts))
    row_start = np.concatenate([[0], np.cumsum(counts)])
    starts_m = np.concatenate(starts).astype(np.float32) if starts else np.zeros(0, np.float32)
    ends_m = np.concatenate(ends).astype(np.float32) if ends else np.zeros(0, np.float32)
    first = np.full((len(counts), FIRST_INTERVALS, 2), np.inf, np.float32)
    rank = np.arange(len(row)) - row_start[row]
    kept = rank < FIRST_INTERVALS
    first[row[kept], rank[kept], 0] = starts_m[kept]
    first[row[kept], rank[kept], 1] = ends_m[kept]
    return BeamTable(
        n_beams=n_beams,
        strip_m=strip_m,
        n_strips=n_strips,
        cos=cos,
        sin=sin,
        u_lo_m=u_lo,
        row_start=row_start.astype(np.int32),
        starts_m=starts_m,
        ends_m=ends_m,
        first_intervals=first,
        search_steps=max(1, int(counts.max(initial=0))).bit_length(),
    )


def _direction_intervals(
    discs: tuple[np.ndarray, np.ndarray, np.ndarray],
    cos: np.ndarray,
    sin: np.ndarray,
    u_lo: np.ndarray,
    strip_m: float,
    stride: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merged chord intervals of the discs (centres ``cx``, ``cy``, radii ``r``, m) on the
    strip centre lines of a few directions: rows (local to these directions, ``stride`` per
    direction, sorted), starts and ends (m along the beam)."""
    cx, cy, r = discs
    u = np.outer(cos, cy) - np.outer(sin, cx)  # (B, K)
    v = np.outer(cos, cx) + np.outer(sin, cy)
    rel = (u - u_lo[:, None]) / strip_m - 0.5  # strip j's centre line at rel == j
    first = np.ceil(rel - r / strip_m).astype(np.int64)
    last = np.floor(rel + r / strip_m).astype(np.int64)
    count = np.maximum(last - first + 1, 0).reshape(-1)
    pair = np.repeat(np.arange(count.size), count)
    step = np.arange(len(pair)) - np.repeat(np.cumsum(count) - count, count)
    strip = first.reshape(-1)[pair] + step
    beam = pair // len(r)
    disc = pair % len(r)
    offset = u_lo[beam] + (strip + 0.5) * strip_m - u.reshape(-1)[pair]
    half = np.sqrt(np.maximum(r[disc] ** 2 - offset**2, 0.0))
    centre = v.reshape(-1)[pair]
    row = beam * stride + strip + 1
    s, e = centre - half, centre + half
    if len(row) == 0:  # every disc narrower than a strip and between centre lines
        return row, s, e
    # Sort by (row, start) and merge overlapping intervals of a row into one.
    span = float(e.max() - s.min()) + 1.0
    base = s.min()
    key_s = row * span + (s - base)
    order = np.argsort(key_s, kind="stable")
    row, s, e, key_s = row[order], s[order], e[order], key_s[order]
    reach = np.maximum.accumulate(row * span + (e - base))
    new = np.ones(len(row), bool)
    new[1:] = key_s[1:] > reach[:-1]
    group_first = np.flatnonzero(new)
    group_last = np.append(group_first[1:], len(row)) - 1
    merged_end = reach[group_last] - row[group_last] * span + base
    return row[group_first], s[group_first], merged_end
