"""Training samples: every step of every training person, LiDAR simulated at the recorded position.

The label of step ``t`` is the person's velocity ``(l_{t+1} - l_t) / dt``: its direction bin and
its speed. A step where the person stands still (speed below 1 mm/s) has no direction of its
own; it takes the direction of the person's previous labelled step (or the direction to the goal
on the first step), so that standing still is not read as "walk towards +x".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepmotion.data.scene import Scene
from deepmotion.simulator.encoding import N_BINS, build_state, direction_bin, encode_target
from deepmotion.simulator.lidar import LidarConfig, people_around, scan_batch, scene_walls

STILL_SPEED_MPS = 1e-3


@dataclass(frozen=True)
class Samples:
    """Per-step arrays (S rows), grouped in tracks: rows ``offsets[k]:offsets[k+1]`` are the
    consecutive steps of track ``k`` (one person in one scene)."""

    scan_prev_m: np.ndarray  # (S, 360) float32, z_{t-1}
    scan_m: np.ndarray  # (S, 360) float32, z_t
    target: np.ndarray  # (S, 361) float32, tau_t
    direction_bin: np.ndarray  # (S,) int64, label
    speed_mps: np.ndarray  # (S,) float32, label
    offsets: np.ndarray  # (K + 1,) int64
    scene: np.ndarray  # (K,) scene names
    person_id: np.ndarray  # (K,) int64

    def __len__(self) -> int:
        return len(self.speed_mps)

    @property
    def n_tracks(self) -> int:
        return len(self.person_id)

    def track_lengths(self) -> np.ndarray:
        return np.diff(self.offsets)

    def states(self, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        """The (R, 2, 721) float32 states of the selected rows."""
        return build_state(self.scan_prev_m[rows], self.scan_m[rows], self.target[rows])

    def select_tracks(self, tracks: np.ndarray) -> Samples:
        """The samples of the given track indices, in that order."""
        tracks = np.asarray(tracks, dtype=np.int64)
        rows = np.concatenate(
            [np.arange(self.offsets[k], self.offsets[k + 1]) for k in tracks]
            or [np.zeros(0, np.int64)]
        )
        lengths = self.track_lengths()[tracks]
        return Samples(
            scan_prev_m=self.scan_prev_m[rows],
            scan_m=self.scan_m[rows],
            target=self.target[rows],
            direction_bin=self.direction_bin[rows],
            speed_mps=self.speed_mps[rows],
            offsets=_offsets(lengths),
            scene=self.scene[tracks],
            person_id=self.person_id[tracks],
        )

    def rotated(self, shift_bins: np.ndarray | int) -> Samples:
        """The samples of the scene rotated by ``shift_bins`` degrees counter-clockwise.

        ``shift_bins`` is one integer for all rows, or one per row (S,). For integer-degree
        rotations in the world frame this is exact: beam ``k`` becomes beam ``k + shift``, and
        so do the target one-hot and the direction label. Distances and speeds are unchanged.
        """
        shift = np.broadcast_to(np.asarray(shift_bins, dtype=np.int64), (len(self),))
        cols = np.mod(np.arange(N_BINS)[None, :] - shift[:, None], N_BINS)
        target = self.target.copy()
        target[:, :N_BINS] = np.take_along_axis(self.target[:, :N_BINS], cols, axis=1)
        return Samples(
            scan_prev_m=np.take_along_axis(self.scan_prev_m, cols, axis=1),
            scan_m=np.take_along_axis(self.scan_m, cols, axis=1),
            target=target,
            direction_bin=np.mod(self.direction_bin + shift, N_BINS),
            speed_mps=self.speed_mps,
            offsets=self.offsets,
            scene=self.scene,
            person_id=self.person_id,
        )


def _offsets(lengths: np.ndarray) -> np.ndarray:
    """Track boundaries (K + 1,) from track lengths (K,)."""
    return np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)


def concatenate(parts: list[Samples]) -> Samples:
    """Join sample sets track-wise."""
    parts = [p for p in parts if p.n_tracks]
    if not parts:
        raise ValueError("no samples to concatenate")
    lengths = np.concatenate([p.track_lengths() for p in parts])
    return Samples(
        scan_prev_m=np.concatenate([p.scan_prev_m for p in parts]),
        scan_m=np.concatenate([p.scan_m for p in parts]),
        target=np.concatenate([p.target for p in parts]),
        direction_bin=np.concatenate([p.direction_bin for p in parts]),
        speed_mps=np.concatenate([p.speed_mps for p in parts]),
        offsets=_offsets(lengths),
        scene=np.concatenate([p.scene for p in parts]),
        person_id=np.concatenate([p.person_id for p in parts]),
    )


def build_samples(
    scene: Scene, person_ids: list[int] | np.ndarray, lidar: LidarConfig | None = None
) -> Samples:
    """Every labelled step of each person (people with fewer than 2 positions give none, and
    so does an agent that is not a pedestrian: only pedestrians are imitated)."""
    lidar = lidar or LidarConfig()
    tracks = [scene.track(p) for p in person_ids]
    tracks = [t for t in tracks if len(t) >= 2 and t.is_pedestrian]
    xy = np.concatenate([t.xy_m for t in tracks])
    frames = np.concatenate([t.frames for t in tracks])
    owner = np.concatenate([np.full(len(t), t.person_id) for t in tracks])
    people_xy, present = people_around(scene, frames, owner)
    scans = scan_batch(scene_walls(scene), xy, people_xy, present, lidar).astype(np.float32)

    prev_rows, rows, goals, bins, speeds = [], [], [], [], []
    start = 0
    for track in tracks:
        n = len(track)
        here = np.arange(start, start + n - 1)
        prev_rows.append(np.concatenate([[start], here[:-1]]))
        rows.append(here)
        goals.append(np.repeat(track.goal_xy_m[None], n - 1, axis=0))
        dt = np.diff(track.frames) / scene.frame_step * scene.dt_s
        velocity = np.diff(track.xy_m, axis=0) / dt[:, None]
        speed = np.linalg.norm(velocity, axis=1)
        direction = direction_bin(velocity)
        still = speed < STILL_SPEED_MPS
        to_goal = direction_bin(track.goal_xy_m - track.xy_m[0])
        for t in np.nonzero(still)[0]:
            direction[t] = direction[t - 1] if t > 0 else to_goal
        bins.append(direction)
        speeds.append(speed)
        start += n
    prev_idx = np.concatenate(prev_rows)
    idx = np.concatenate(rows)
    lengths = np.array([len(t) - 1 for t in tracks], dtype=np.int64)
    return Samples(
        scan_prev_m=scans[prev_idx],
        scan_m=scans[idx],
        target=encode_target(xy[idx], np.concatenate(goals)),
        direction_bin=np.concatenate(bins).astype(np.int64),
        speed_mps=np.concatenate(speeds).astype(np.float32),
        offsets=_offsets(lengths),
        scene=np.array([scene.name] * len(tracks)),
        person_id=np.array([t.person_id for t in tracks], dtype=np.int64),
    )
