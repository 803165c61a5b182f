"""What the benchmarks feed the code they time: rows of a scene's recording, and observations
of bare states for policies that read the state (no PyTorch here)."""

from __future__ import annotations

import numpy as np

from deepmotion.data.scene import Scene
from deepmotion.simulator.lidar import LidarConfig
from deepmotion.simulator.policy import Observation


def recorded_rows(
    scene: Scene, n: int, rng: np.random.Generator, people: list[int] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``n`` random annotated rows of ``people`` (default: the pedestrians of ``scene``),
    drawn with ``rng``: their frames (n,), positions (n, 2), persons (n,) and those persons'
    last positions (n, 2)."""
    tracks = [scene.track(p) for p in (scene.people if people is None else people)]
    frames = np.concatenate([t.frames for t in tracks])
    xy = np.concatenate([t.xy_m for t in tracks])
    owner = np.concatenate([np.full(len(t), t.person_id) for t in tracks])
    last = np.concatenate([np.repeat(t.xy_m[-1:], len(t), axis=0) for t in tracks])
    rows = rng.choice(len(frames), size=n, replace=len(frames) < n)
    return frames[rows], xy[rows], owner[rows], last[rows]


def state_observation(state: np.ndarray, lidar_range_m: float = LidarConfig.range_m) -> Observation:
    """An observation of ``state`` (n, 2, 721) alone, for policies that read the state: nobody
    else present, every episode active, at step 0."""
    n = len(state)
    nan = np.full((n, 1, 2), np.nan)
    return Observation(
        state=state,
        robot_xy_m=np.zeros((n, 2)),
        robot_velocity_mps=np.zeros((n, 2)),
        goal_xy_m=np.zeros((n, 2)),
        people_xy_m=nan,
        people_velocity_mps=nan,
        people_present=np.zeros((n, 1), bool),
        active=np.ones(n, bool),
        step=0,
        dt_s=0.4,
        scene=None,  # type: ignore[arg-type]
        person_ids=np.arange(n),
        lidar_range_m=lidar_range_m,
    )
