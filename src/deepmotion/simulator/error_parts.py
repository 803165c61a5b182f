"""Where a simulated crowd's distance to the recording comes from (``crowd calibrate --breakdown``).

The calibration error (:mod:`deepmotion.simulator.calibrate`) is the mean distance between
each simulated person and their recorded position at the same frame. :func:`error_parts`
splits each person-frame's offset (simulated minus recorded) along the person's straight line
from entry to goal and across it:

* ``along_m``: the mean |along-line part| (timing: ahead of or behind the recorded person);
* ``ahead_m``: the mean signed along-line part (> 0: the simulated people are ahead, early);
* ``cross_m``: the mean |across-line part| (the path's shape);
* ``path_m``: the mean distance of each simulated position to the recorded track as a curve,
  whatever the time (a detour in the right place but late scores 0 here).

:func:`straight_line_history` is the desired motion without any simulation: each person on
the straight line from their recorded position at entry to their goal, either at their
preferred speed (``Scene.person_speed_mps``, recorded path length over duration; staying at
the goal once there) or timed to arrive at their recorded last frame. Through walls, at any
speed: the reference for what the walkers' desired path alone costs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from deepmotion.data.scene import Scene, Track


@dataclass(frozen=True)
class ErrorParts:
    """:func:`error_parts`'s figures, in m (module doc); NaN: nobody."""

    along_m: float = float("nan")
    ahead_m: float = float("nan")
    cross_m: float = float("nan")
    path_m: float = float("nan")

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def recorded_at(track: Track, at: np.ndarray) -> np.ndarray:
    """(T, 2) ``track``'s positions at frames ``at``, linearly interpolated."""
    return np.stack(
        [
            np.interp(at, track.frames, track.xy_m[:, 0]),
            np.interp(at, track.frames, track.xy_m[:, 1]),
        ],
        axis=1,
    )


def hold_last(xy: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """``xy`` (T, 2) with every unseen row after the first seen one set to the last seen."""
    index = np.where(seen, np.arange(len(xy)), -1)
    index = np.maximum.accumulate(index)
    return np.where((index >= 0)[:, None], xy[np.maximum(index, 0)], np.nan)


def _polyline_distance_m(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """(n,) each point's distance to the polyline ``line`` (m, 2)."""
    if len(line) < 2:
        return np.linalg.norm(points - line[:1], axis=1)
    a, ab = line[:-1], np.diff(line, axis=0)
    length2 = np.maximum(np.sum(ab * ab, axis=1), 1e-12)
    s = np.clip(np.sum((points[:, None, :] - a) * ab, axis=-1) / length2, 0.0, 1.0)
    return np.linalg.norm(points[:, None, :] - (a + s[..., None] * ab), axis=-1).min(axis=1)


def person_offsets(
    scene: Scene, person_id: int, history: np.ndarray, frames: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """One person's simulated positions (n, 2) and recorded ones (n, 2) at the frames of their
    recorded track from their entry on (after leaving, where they left); ``history`` (T, 2) is
    their simulated column (NaN where absent). None if they were never there."""
    track = scene.track(int(person_id))
    inside = (frames >= track.frames[0]) & (frames <= track.frames[-1])
    simulated = history[inside]
    seen = np.isfinite(simulated[:, 0])
    if not seen.any():
        return None
    simulated = hold_last(simulated, seen)
    keep = np.isfinite(simulated[:, 0])
    return simulated[keep], recorded_at(track, frames[inside])[keep]


def error_parts(
    scene: Scene, ids: np.ndarray, history: np.ndarray, frames: np.ndarray
) -> ErrorParts:
    """The :class:`ErrorParts` of the simulated ``history`` (T, Q, 2) of people ``ids`` (Q,)
    (-1: an empty slot) at the simulator's ``frames`` (T,)."""
    along, ahead, cross, path = [], [], [], []
    for q, pid in enumerate(ids):
        pair = None if pid < 0 else person_offsets(scene, int(pid), history[:, q], frames)
        if pair is None:
            continue
        simulated, recorded = pair
        line = scene.track(int(pid)).goal_xy_m - recorded[0]
        norm = float(np.linalg.norm(line))
        u = line / norm if norm > 1e-6 else np.array([1.0, 0.0])
        offset = simulated - recorded
        part = offset @ u
        along.append(np.abs(part))
        ahead.append(part)
        cross.append(np.abs(offset @ np.array([-u[1], u[0]])))
        path.append(_polyline_distance_m(simulated, scene.track(int(pid)).xy_m))
    if not along:
        return ErrorParts()
    pooled = [float(np.concatenate(x).mean()) for x in (along, ahead, cross, path)]
    return ErrorParts(*pooled)


def straight_line_history(
    scene: Scene, ids: np.ndarray, frames: np.ndarray, *, timed: bool
) -> np.ndarray:
    """(T, Q, 2) each person ``ids`` (Q,) on the straight line from their recorded position at
    their first frame among ``frames`` (T,) to their goal, at their preferred speed (staying at
    the goal) or, ``timed``, arriving at their recorded last frame; NaN outside their track."""
    out = np.full((len(frames), len(ids), 2), np.nan)
    for q, pid in enumerate(ids):
        if pid < 0:
            continue
        track = scene.track(int(pid))
        at = frames[(frames >= track.frames[0]) & (frames <= track.frames[-1])]
        if len(at) == 0:
            continue
        start, goal = recorded_at(track, at[:1])[0], track.goal_xy_m
        t_s = (at - at[0]) / scene.frame_step * scene.dt_s
        length_m = float(np.linalg.norm(goal - start))
        if timed:
            share = t_s / max(float(t_s[-1]), 1e-9)
        else:
            share = np.minimum(scene.person_speed_mps(int(pid)) * t_s / max(length_m, 1e-9), 1.0)
        rows = np.searchsorted(frames, at)
        out[rows, q] = start + share[:, None] * (goal - start)
    return out
