"""Resampling tracks recorded at their own rate onto the simulator's step (0.4 s).

The Stanford Drone Dataset (30 fps) and the Edinburgh Informatics Forum tracks (about 9 fps)
are not annotated at 2.5 Hz. Their tracks are resampled onto one grid shared by the whole
scene: times ``k * step`` (k an integer, time 0 at the source's frame 0), positions linearly
interpolated between a track's two source samples around each grid time. Interpolation never
bridges a gap: where a track has no sample for more than :data:`MAX_GAP_S` (0.8 s, two steps),
it is cut into pieces, each resampled on its own, so no position is ever made up inside the
gap. A piece gets the grid times inside its own span; one that holds no grid time (shorter
than a step, between two grid times) has no position and is dropped; one with a single grid
time is kept (it is in the scans at that step; with one position nobody imitates it).

Piece ids: piece ``j`` (0, 1, ...) of the source's track ``i`` gets the id
``i * PIECE_BASE + j``, so ``id // PIECE_BASE`` is the track id of the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from deepmotion.errors import DeepMotionError

MAX_GAP_S = 0.8
PIECE_BASE = 1000


@dataclass(frozen=True)
class Resampled:
    """Tracks on the grid, sorted by id, then step: ``ids`` (N,), grid steps ``k`` (N,),
    positions ``xy`` (N, 2) in the source's units; ``dropped`` pieces had no grid time."""

    ids: np.ndarray
    k: np.ndarray
    xy: np.ndarray
    pieces: int
    dropped: int


def grid_frames_per_step(fps: float, step_s: float) -> Fraction:
    """Source frames per grid step as an exact fraction (30 fps, 0.4 s: 12; 9 fps: 18/5)."""
    return Fraction(fps).limit_denominator(1000) * Fraction(step_s).limit_denominator(1000)


def resample_tracks(
    ids: np.ndarray,
    frames: np.ndarray,
    xy: np.ndarray,
    per_step: Fraction,
    max_gap_frames: float,
    path: Path,
    breaks: np.ndarray | None = None,
) -> Resampled:
    """Resample tracks given by ``ids`` (N,), integer ``frames`` (N,) and positions ``xy``
    (N, 2), all sorted by id, then frame, onto the grid of ``per_step`` source frames per
    step. A frame difference above ``max_gap_frames`` cuts a track (module doc), and so does
    each row index in ``breaks`` (a piece starts there); within a piece frames must increase."""
    n = len(ids)
    if n == 0:
        return Resampled(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2)), 0, 0)
    num, den = per_step.numerator, per_step.denominator
    cut = np.ones(n, bool)  # where a piece starts
    cut[1:] = (ids[1:] != ids[:-1]) | (np.diff(frames) > max_gap_frames)
    if breaks is not None:
        cut[np.asarray(breaks, dtype=np.int64)] = True
    if (np.diff(frames)[~cut[1:]] <= 0).any():
        i = int(np.argmax(np.diff(frames)[~cut[1:]] <= 0))
        raise DeepMotionError(
            f"track {int(ids[1:][~cut[1:]][i])}: frame numbers do not increase; expected "
            "increasing frames along a track",
            file=path,
        )
    starts = np.flatnonzero(cut)
    ends = np.append(starts[1:], n)
    source = ids[starts]
    new_track = np.ones(len(starts), bool)
    new_track[1:] = source[1:] != source[:-1]
    track_start = np.flatnonzero(new_track)
    piece_index = np.arange(len(starts)) - np.repeat(
        track_start, np.diff(np.append(track_start, len(starts)))
    )
    if piece_index.max() >= PIECE_BASE:
        i = int(np.argmax(piece_index >= PIECE_BASE))
        raise DeepMotionError(
            f"track {int(source[i])} falls into more than {PIECE_BASE} pieces at gaps longer "
            f"than {MAX_GAP_S:g} s; expected tracks with fewer gaps",
            file=path,
        )
    f0 = frames[starts].astype(np.int64)
    f1 = frames[ends - 1].astype(np.int64)
    k_lo = -((-f0 * den) // num)  # ceil(f0 / per_step), exact
    k_hi = (f1 * den) // num  # floor(f1 / per_step), exact
    count = np.maximum(k_hi - k_lo + 1, 0)
    out_ids = np.repeat(source.astype(np.int64) * PIECE_BASE + piece_index, count)
    out_k = np.repeat(k_lo, count) + (
        np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    )
    out_xy = np.empty((len(out_k), 2))
    grid = out_k * (num / den)
    pos = 0
    for lo, hi, c in zip(starts, ends, count, strict=True):
        if c == 0:
            continue
        g = grid[pos : pos + c]
        f = frames[lo:hi]
        out_xy[pos : pos + c, 0] = np.interp(g, f, xy[lo:hi, 0])
        out_xy[pos : pos + c, 1] = np.interp(g, f, xy[lo:hi, 1])
        pos += c
    return Resampled(out_ids, out_k, out_xy, len(starts), int((count == 0).sum()))
