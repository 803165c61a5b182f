"""The static map cast once per map: a directional table of the wall intervals along each beam.

The fast LiDAR caster (``LidarConfig(caster="fast")``) looks the static map up in a
:class:`BeamTable` instead of casting every beam against every wall disc. For each beam
direction the plane is cut into strips of width :data:`STRIP_M` parallel to the beam; along
the centre line of each strip the wall discs (the map's boundary discs) are exact chords,
merged into disjoint sorted intervals. A beam from a robot looks up the strip its origin lies
in and the first interval ending ahead of it: the distance to that interval's start, 0 if the
origin is inside it. Beams ``b`` and ``b + n_beams / 2`` (opposite, for an even beam count)
run along the same lines, so they share one row: the interval before the robot's position
answers the opposite beam. Each row's first :data:`FIRST_INTERVALS` intervals are kept side
by side (one memory access per pair of beams); the rare beams whose answer lies further on
search the row's full list.

Bound: every fast beam is the exact beam (the exact caster's ray-disc entry distance, to the
float32 rounding of the stored interval ends, a few micrometres) of an origin moved sideways,
perpendicular to that beam, by at most ``STRIP_M / 2`` (5 mm); a robot whose centre lies in a
wall disc sees 0 on every beam, as with the exact caster. Where a beam meets a wall at
incidence ``a`` from the surface normal this moves the return by about ``5 mm * tan(a)``; a
beam that grazes a wall's edge within 5 mm may pass it (or stop at it) where the exact one
does not. This is the order of the map's own resolution (a wall disc reaches one pixel,
2-4 cm on the ETH maps, beyond its pixel). The structure is in the spirit of range_libc's
CDDT (compressed directional distance transform), but exact along the beam and in the beams'
own directions (no angle discretisation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepmotion.data.obstacles import Discs

# Width (m) of the strips parallel to each beam: the sideways shift of a fast beam's origin
# is at most half of it.
STRIP_M = 0.01
# Line directions handled together while the table is built (bounds its peak memory).
BUILD_DIRECTIONS = 30
# Intervals of each row kept side by side in one record (``BeamTable.first_intervals``): the
# beams whose answer lies further (about 1 in 70 on the ETH maps) search the row's full list.
FIRST_INTERVALS = 4
# Robots looked up together by BeamTable.cast (their temporaries stay in the CPU's cache).
CAST_ROBOTS = 64


@dataclass(frozen=True, eq=False)
class BeamTable:
    """Wall intervals along the centre lines of the strips of every line direction.

    Line direction ``l`` is beam ``l``'s, for ``l < n_lines`` (``n_lines`` is ``n_beams / 2``
    for an even beam count, beam ``l + n_lines`` then looking the opposite way along the same
    lines; else ``n_beams``). Row ``l * (n_strips + 2) + j + 1`` is strip ``j`` of direction
    ``l`` (centre line at sideways coordinate ``u_lo_m[l] + (j + 0.5) * strip_m``; rows
    ``j = -1`` and ``j = n_strips`` stand for everything beyond the map and stay empty); its
    intervals are ``starts_m[row_start[row] : row_start[row + 1]]`` to the same ``ends_m``,
    along-beam coordinates (m), sorted and disjoint. ``first_intervals[row]`` holds the row's
    first :data:`FIRST_INTERVALS` (start, end) pairs, padded with +inf.
    """

    n_beams: int
    n_lines: int
    strip_m: float
    n_strips: int
    cos: np.ndarray  # (n_lines,) line directions, as beam_directions gives the beams'
    sin: np.ndarray
    u_lo_m: np.ndarray  # (n_lines,) sideways coordinate of each direction's first strip edge
    row_start: np.ndarray  # (rows + 1,) int32
    starts_m: np.ndarray  # (M,) float32
    ends_m: np.ndarray  # (M,) float32
    first_intervals: np.ndarray  # (rows, FIRST_INTERVALS, 2) float32
    search_steps: int  # binary search iterations: enough for the longest row

    @property
    def nbytes(self) -> int:
        """Memory held by the table (bytes)."""
        arrays = (self.row_start, self.starts_m, self.ends_m, self.first_intervals)
        return int(sum(a.nbytes for a in arrays))

    @property
    def paired(self) -> bool:
        """True when opposite beams share the rows (an even beam count)."""
        return self.n_lines < self.n_beams

    def cast(self, origin_m: np.ndarray, range_m: float) -> np.ndarray:
        """(N, n_beams) distances (m) from ``origin_m`` (N, 2) to the walls along every beam,
        capped at ``range_m`` (a robot inside a wall disc is not handled here). The result
        does not depend on the blocking (:data:`CAST_ROBOTS`)."""
        origin_m = np.asarray(origin_m, dtype=np.float64)
        out = np.empty((len(origin_m), self.n_beams))
        deep = []  # (robot, line, row, along-beam coordinate) of the beams to search further
        for lo in range(0, len(origin_m), CAST_ROBOTS):
            robot, line, rows, v = self._cast_block(
                origin_m[lo : lo + CAST_ROBOTS], out[lo : lo + CAST_ROBOTS]
            )
            deep.append((robot + lo, line, rows, v))
        robot, line, rows, v = (np.concatenate(parts) for parts in zip(*deep, strict=True))
        if len(robot):
            ahead, behind = self._search(rows, v)
            out[robot, line] = ahead
            if self.paired:
                out[robot, line + self.n_lines] = behind
        np.minimum(out, range_m, out=out)  # inf (no interval that way) becomes the range
        return out

    def _cast_block(self, origin_m: np.ndarray, out: np.ndarray) -> tuple[np.ndarray, ...]:
        """Distances (m, inf where no wall is that way) from ``origin_m`` (M, 2) into ``out``
        (M, n_beams) by each row's first intervals; returns the beams whose answer lies
        further on: their robots, lines, rows and along-beam coordinates (m)."""
        m, n_lines, width = len(origin_m), self.n_lines, 2 * FIRST_INTERVALS
        x, y = origin_m[:, :1], origin_m[:, 1:]
        u = y * self.cos  # (M, n_lines) sideways coordinate, in strips from the first row
        u -= x * self.sin
        u -= self.u_lo_m
        u *= 1.0 / self.strip_m
        u += 1.0  # row 0 of each direction: before its first strip
        np.clip(u, 0.0, self.n_strips + 1.5, out=u)  # >= 0, so truncation is floor
        rows = u.astype(np.intp).reshape(-1)
        rows += np.tile(np.arange(n_lines) * (self.n_strips + 2), m)
        v = x * self.cos  # along the line
        v += y * self.sin
        v = v.reshape(-1)
        # The first FIRST_INTERVALS intervals of every row, padded with +inf: one record each.
        first = np.take(self.first_intervals, rows, axis=0).reshape(-1)
        passed = np.zeros(len(v), np.intp)  # how many of them end behind the robot
        for k in range(FIRST_INTERVALS):
            passed += first[2 * k + 1 :: width] <= v
        at = np.minimum(passed, FIRST_INTERVALS - 1)  # the next interval, as a flat index
        at *= 2
        at += np.arange(0, len(first), width)
        start = np.take(first, at).astype(np.float64)
        ahead = start - v
        np.maximum(ahead, 0.0, out=ahead)
        out[:, :n_lines] = ahead.reshape(m, n_lines)
        if self.paired:  # the opposite beam: back to the end of the interval before
            end_before = np.take(first, np.maximum(at - 1, 0)).astype(np.float64)
            end_before[passed == 0] = -np.inf
            behind = v - end_before
            behind[start <= v] = 0.0  # inside the next interval
            out[:, n_lines:] = behind.reshape(m, n_lines)
        deep = np.flatnonzero(passed == FIRST_INTERVALS)  # the answer lies further on
        return deep // n_lines, deep % n_lines, rows[deep], v[deep]

    def _search(self, rows: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances (m, inf if none) ahead and behind ``v`` along ``rows`` whose first
        FIRST_INTERVALS intervals all end behind it (a binary search of the full rows)."""
        lo = self.row_start[rows].astype(np.int64) + FIRST_INTERVALS
        end = self.row_start[rows + 1].astype(np.int64)
        hi = end.copy()
        for _ in range(self.search_steps):  # lo: the first interval ending beyond v
            mid = (lo + hi) >> 1
            further = (mid < hi) & (self.ends_m[np.minimum(mid, len(self.ends_m) - 1)] > v)
            hi = np.where(further, mid, hi)
            lo = np.where(further, lo, np.minimum(mid + 1, hi))
        start = np.full(len(rows), np.inf)
        start[lo < end] = self.starts_m[lo[lo < end]]
        ahead = np.maximum(start - v, 0.0)
        behind = np.where(start <= v, 0.0, v - self.ends_m[lo - 1])
        return ahead, behind


def build_beam_table(discs: Discs, n_beams: int, strip_m: float = STRIP_M) -> BeamTable:
    """The :class:`BeamTable` of ``discs`` for ``n_beams`` beams (built once per map)."""
    n_lines = n_beams // 2 if n_beams % 2 == 0 else n_beams
    angles = np.deg2rad(np.arange(n_lines) * (360.0 / n_beams))  # as beam_directions
    cos, sin = np.cos(angles), np.sin(angles)
    cx, cy, r = discs.centres_m[:, 0], discs.centres_m[:, 1], discs.radii_m
    n_strips, u_lo = 0, np.zeros(n_lines)
    if len(r):
        u = np.outer(cos, cy) - np.outer(sin, cx)  # (n_lines, K)
        u_lo = (u - r).min(axis=1) - strip_m
        n_strips = int(np.ceil(((u + r).max(axis=1) - u_lo).max() / strip_m)) + 1
    stride = n_strips + 2
    rows, starts, ends = [np.zeros(0, np.int64)], [np.zeros(0)], [np.zeros(0)]
    for b0 in range(0, n_lines if len(r) else 0, BUILD_DIRECTIONS):
        lines = np.arange(b0, min(b0 + BUILD_DIRECTIONS, n_lines))
        row, start, end = _direction_intervals(
            (cx, cy, r), cos[lines], sin[lines], u_lo[lines], strip_m, stride
        )
        rows.append(row + b0 * stride)
        starts.append(start)
        ends.append(end)
    row = np.concatenate(rows)
    counts = np.bincount(row, minlength=n_lines * stride)
    row_start = np.concatenate([[0], np.cumsum(counts)])
    starts_m = np.concatenate(starts).astype(np.float32)
    ends_m = np.concatenate(ends).astype(np.float32)
    first = np.full((len(counts), FIRST_INTERVALS, 2), np.inf, np.float32)
    rank = np.arange(len(row)) - row_start[row]
    kept = rank < FIRST_INTERVALS
    first[row[kept], rank[kept], 0] = starts_m[kept]
    first[row[kept], rank[kept], 1] = ends_m[kept]
    return BeamTable(
        n_beams=n_beams,
        n_lines=n_lines,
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
