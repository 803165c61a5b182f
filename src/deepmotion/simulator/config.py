"""The simulator's settings (one frozen dataclass, parsed once and passed explicitly)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from deepmotion.errors import DeepMotionError
from deepmotion.simulator.constants import (
    CROWD_MODES,
    LIDAR_RANGE_M,
    MAX_STEPS,
    SIMULATED_CROWDS,
)

if TYPE_CHECKING:  # numpy: loaded where a LiDAR is made, not for the defaults
    from deepmotion.simulator.lidar import LidarConfig


@dataclass(frozen=True)
class SimConfig:
    """Simulator settings (docs/conventions.md: Simulator and LiDAR). Times in seconds, lengths in metres."""

    lidar_range_m: float = LIDAR_RANGE_M
    n_beams: int = 360
    robot_radius_m: float = 0.2
    person_radius_m: float = 0.2
    goal_tolerance_m: float = 0.5
    max_steps: int = MAX_STEPS
    max_speed_mps: float = 2.5
    # Extra clearance the wall stop keeps between the robot's centre and an obstacle pixel.
    # 0 (default): the map marks where a person's centre cannot be, as the ETH annotations
    # (centres of people) already come within a body radius of the drawn obstacles.
    wall_margin_m: float = 0.0
    # False: the LiDAR sees the static map only (the people-blind ablation, rows METHOD@blind);
    # contacts, gaps and the privileged people fields of the observation are unchanged.
    lidar_sees_people: bool = True
    # Centre distance at or below which a people contact is also a close contact (the second
    # contact count, TrajNet++'s collision threshold); the body contact stays at both radii.
    close_contact_m: float = 0.2
    # The other people: "replay" (as recorded, ignoring the robot), "reactive" (simulated
    # from their recorded starts and goals by the social force model: deepmotion.simulator.crowd),
    # "power_law" (the same people, the social force plus the time-to-collision power law:
    # deepmotion.simulator.power_law) or "orca" (moved by ORCA: deepmotion.simulator.orca_crowd).
    crowd: str = "replay"
    # True: the robot knows the static map and steers along its shortest path round the walls
    # (deepmotion.simulator.route): the goal it is shown is the route goal wherever a wall
    # lies on the straight line to its goal. False (the paper's task): it is shown its goal.
    route: bool = False

    def __post_init__(self) -> None:
        lengths = (
            self.robot_radius_m,
            self.goal_tolerance_m,
            self.wall_margin_m,
            self.close_contact_m,
        )
        if (
            self.max_steps <= 0
            or not all(math.isfinite(v) and v >= 0 for v in lengths)
            or not (math.isfinite(self.max_speed_mps) and self.max_speed_mps > 0)
        ):
            raise DeepMotionError(
                "SimConfig needs max_steps > 0, finite radii, goal_tolerance_m, wall_margin_m "
                f"and close_contact_m >= 0 and a finite max_speed_mps > 0: {self}"
            )
        if self.crowd not in CROWD_MODES:
            raise DeepMotionError(
                f"SimConfig.crowd must be one of {', '.join(CROWD_MODES)}, got {self.crowd!r}"
            )
        self.lidar  # noqa: B018 - checks the LiDAR settings now, not at the first scan

    @property
    def simulated_crowd(self) -> bool:
        """True when the other people are simulated (reactive, power_law or orca), not replayed."""
        return self.crowd in SIMULATED_CROWDS

    @property
    def lidar(self) -> LidarConfig:
        from deepmotion.simulator.lidar import LidarConfig

        return LidarConfig(
            n_beams=self.n_beams, range_m=self.lidar_range_m, person_radius_m=self.person_radius_m
        )
