"""The contract between the simulator and anything that drives a robot in it.

Networks, the social force model and the straight-line floors all implement :class:`Policy`:
``reset`` at the start of a batch of episodes, then ``act`` once per step on the whole batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from deepmotion.data.scene import Scene
from deepmotion.simulator.lidar import LidarConfig


@dataclass(frozen=True)
class Observation:
    """What a batch of N robots can see at one step.

    Learned policies use ``state`` only (the 2 x 721 matrix ``[[z_{t-1}, tau_t], [z_t, tau_t]]``). Classical
    baselines are privileged and may read the true positions and velocities of the people.
    """

    state: np.ndarray  # (N, 2, 721) float32: [[z_{t-1}, tau_t], [z_t, tau_t]]
    robot_xy_m: np.ndarray  # (N, 2)
    robot_velocity_mps: np.ndarray  # (N, 2), the last move divided by dt_s
    goal_xy_m: np.ndarray  # (N, 2)
    people_xy_m: np.ndarray  # (N, P, 2), NaN where absent
    people_velocity_mps: np.ndarray  # (N, P, 2), NaN where absent
    people_present: np.ndarray  # (N, P) bool
    active: np.ndarray  # (N,) bool, False once an episode has ended
    step: int
    dt_s: float
    scene: Scene
    person_ids: np.ndarray  # (N,) the person each robot replaces
    # The LiDAR's range: a beam of the state this long saw nothing.
    lidar_range_m: float = LidarConfig.range_m


@dataclass(frozen=True)
class Action:
    """Headings in degrees (world frame, counter-clockwise from +x) and speeds in m/s, (N,)."""

    heading_deg: np.ndarray
    speed_mps: np.ndarray


@runtime_checkable
class Policy(Protocol):
    """Drives a batch of robots. ``reset`` starts new episodes; ``act`` maps one step."""

    name: str

    def reset(self, n_episodes: int) -> None: ...

    def act(self, observation: Observation) -> Action: ...
