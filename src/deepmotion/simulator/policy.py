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
    """Drives a batch of robots: anything with these three members is a policy (no base class
    to inherit), which ``deepmotion evaluate --policy package.module:Class`` (or
    ``path/to/file.py:Class``) scores beside the package's own rows.

    - ``name``: a str, the row's key in the results table (1 to 64 letters, digits and
      ``_ @ . -``).
    - ``reset(n_episodes)``: called before every batch of episodes (one batch per scene); forget
      everything of the previous batch (a recurrent state, for instance).
    - ``act(observation) -> Action``: called once per simulator step (0.4 s) with the whole
      batch's :class:`Observation`, N = ``n_episodes`` rows; return an :class:`Action` of N
      headings (degrees, world frame, counter-clockwise from +x) and N speeds (m/s), finite
      where ``observation.active`` (a NaN is an error); the simulator clips the speeds to
      [0, ``SimConfig.max_speed_mps``] and stops a move at a wall (a wall contact). Rows whose
      ``observation.active`` is False have ended: their action is ignored.

    A learned policy reads ``observation.state`` only, the (N, 2, 721) LiDAR-and-goal matrix the
    networks see; a privileged planner (``sfm``, ``dwa``) may read the people's true positions
    and velocities, the goal and ``observation.scene`` (the static map). The episode ends at the
    goal (0.5 m) or at the step limit; contacts are counted, never prevented.
    """

    name: str

    def reset(self, n_episodes: int) -> None: ...

    def act(self, observation: Observation) -> Action: ...
