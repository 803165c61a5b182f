"""The ``dwa`` baseline: a dynamic-window style sampling planner (privileged, like ``sfm``).

Every step, for every episode at once:

1. **Candidates.** A fan of headings around the goal bearing (``heading_offsets_deg``) times a
   few speeds (``speed_fractions`` of the replaced person's mean speed,
   ``Scene.person_speed_mps``, as ``sfm``'s v0), plus standing still.
2. **Prediction.** Each candidate is held for ``horizon_steps`` simulator steps (4 x 0.4 s =
   1.6 s by default), its travel capped at the goal distance (the episode ends there). Every
   person present is moved forward at their current (true) velocity.
3. **Rejection.** A candidate is rejected if its predicted gap to anybody (centre distance minus
   ``body_radii_m``) falls below ``clearance_margin_m`` at any of the predicted steps, or if its
   straight move over the horizon would come within ``wall_margin_m`` of an obstacle pixel (the
   simulator's own wall stop, :func:`deepmotion.simulator.walls.wall_stop`, on the static map).
4. **Score.** ``progress_weight * progress - heading_weight * |offset| / 90 deg +
   clearance_weight * min(gap, clearance_cap_m) / clearance_cap_m``, where progress is the
   reduction of the goal distance summed over the predicted steps, divided by what walking
   straight at the goal at the person's speed achieves (1 when nothing is in the way; summing
   over the steps prefers the faster of two candidates that both reach the goal). The best
   moving candidate is taken; if every one is rejected, the candidate (standing still included)
   with the largest predicted gap that does not run into a wall (standing still never does).
   Standing still is only this fallback, never chosen for its score: waiting scores better than
   a detour that first loses ground, so a planner allowed to wait by choice would wait for
   ever in front of an obstacle straight ahead.

A local planner: it goes round a pillar, but a wall across the direct line much wider than its
horizon's detours can hold it (it sways along the wall until the episode times out). The
action never overshoots the goal within one step. Everything is numpy over (episodes,
candidates, predicted steps, people): no Python loop over people or candidates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deepmotion.data.obstacles import ObstacleMap
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.person_speed import PersonSpeeds
from deepmotion.simulator.policy import Action, Observation
from deepmotion.simulator.walls import wall_stop


@dataclass(frozen=True)
class DWAConfig:
    """Settings of :class:`DWAPolicy`. Angles in degrees, lengths in metres.

    Defaults: 13 headings from -90 to +90 degrees around the goal bearing in 15 degree steps; 4
    speeds at 1/4, 1/2, 3/4 and 1 times the person's mean speed (and standing still); a 4-step
    (1.6 s) horizon; candidates rejected below a 0.3 m predicted gap to a person or within
    0.1 m of an obstacle pixel; gaps above 1 m score as 1 m; weights 1 (progress), 0.2 (per 90
    degrees off the goal bearing) and 0.3 (clearance). ``body_radii_m`` is the robot's
    radius plus a person's (the simulator's defaults, 0.2 + 0.2 m).
    """

    heading_offsets_deg: tuple[float, ...] = tuple(float(d) for d in range(-90, 91, 15))
    speed_fractions: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0)
    horizon_steps: int = 4
    clearance_margin_m: float = 0.3
    wall_margin_m: float = 0.1
    clearance_cap_m: float = 1.0
    body_radii_m: float = 0.4
    progress_weight: float = 1.0
    heading_weight: float = 0.2
    clearance_weight: float = 0.3

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "heading_offsets_deg", tuple(float(d) for d in self.heading_offsets_deg)
        )
        object.__setattr__(self, "speed_fractions", tuple(float(f) for f in self.speed_fractions))
        numbers = (
            *self.heading_offsets_deg,
            *self.speed_fractions,
            self.clearance_margin_m,
            self.wall_margin_m,
            self.clearance_cap_m,
            self.body_radii_m,
            self.progress_weight,
            self.heading_weight,
            self.clearance_weight,
        )
        if (
            not self.heading_offsets_deg
            or not self.speed_fractions
            or not all(math.isfinite(v) for v in numbers)
            or min(self.speed_fractions) <= 0
            or self.horizon_steps < 1
            or min(self.clearance_margin_m, self.wall_margin_m, self.body_radii_m) < 0
            or self.clearance_cap_m <= 0
        ):
            raise DeepMotionError(
                "DWAConfig needs at least one heading offset and one speed fraction, finite "
                "numbers, speed fractions > 0, horizon_steps >= 1, margins and body_radii_m "
                f">= 0 and clearance_cap_m > 0: {self}"
            )

    @property
    def n_candidates(self) -> int:
        """Headings x speeds, plus standing still."""
        return len(self.heading_offsets_deg) * len(self.speed_fractions) + 1


@dataclass(frozen=True)
class Plan:
    """The candidates of N episodes (C per episode, the last one standing still) and the pick.

    ``heading_rad`` and ``speed_mps`` (N, C) the candidates; ``gap_m`` (N, C) the smallest
    predicted gap to a person over the horizon (``inf``: nobody); ``into_wall`` (N, C) whether
    the move runs into the static map; ``valid`` (N, C) not rejected; ``score`` (N, C), ``-inf``
    where rejected and for standing still (the fallback); ``choice`` (N,) the index of the
    chosen candidate.
    """

    heading_rad: np.ndarray
    speed_mps: np.ndarray
    gap_m: np.ndarray
    into_wall: np.ndarray
    valid: np.ndarray
    score: np.ndarray
    choice: np.ndarray


def plan(
    config: DWAConfig,
    xy_m: np.ndarray,
    goal_xy_m: np.ndarray,
    speed_mps: np.ndarray,
    dt_s: float,
    people_xy_m: np.ndarray,
    people_velocity_mps: np.ndarray,
    people_present: np.ndarray,
    obstacle_map: ObstacleMap | None,
) -> Plan:
    """Score every candidate of N robots at ``xy_m`` (N, 2) heading for ``goal_xy_m`` (N, 2)
    at the people's mean speeds ``speed_mps`` (N,), among people at ``people_xy_m`` (N, P, 2)
    moving at ``people_velocity_mps`` (N, P, 2) (NaN where absent) where ``people_present``
    (N, P); ``obstacle_map`` None ignores walls. See the module docstring."""
    c = config
    xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    goal = np.asarray(goal_xy_m, dtype=np.float64).reshape(-1, 2)
    v0 = np.asarray(speed_mps, dtype=np.float64).reshape(-1)
    n = len(xy)
    to_goal = goal - xy
    goal_m = np.linalg.norm(to_goal, axis=1)  # (N,)
    bearing = np.arctan2(to_goal[:, 1], to_goal[:, 0])  # (N,)

    # Candidates (N, C): every heading offset at every speed, then standing still.
    offsets = np.radians(np.array(c.heading_offsets_deg))
    fractions = np.array(c.speed_fractions)
    n_moving = len(offsets) * len(fractions)
    offset_c = np.append(np.repeat(offsets, len(fractions)), 0.0)  # (C,)
    fraction_c = np.append(np.tile(fractions, len(offsets)), 0.0)  # (C,)
    heading = bearing[:, None] + offset_c[None, :]
    speed = v0[:, None] * fraction_c[None, :]
    unit = np.stack([np.cos(heading), np.sin(heading)], axis=-1)  # (N, C, 2)

    # Predicted robot positions (N, C, K, 2); travel capped at the goal distance.
    k_s = dt_s * np.arange(1, c.horizon_steps + 1)  # (K,)
    travel = np.minimum(speed[..., None] * k_s, goal_m[:, None, None])  # (N, C, K)
    robot = xy[:, None, None, :] + travel[..., None] * unit[:, :, None, :]

    # People at constant velocity (N, K, P, 2) and the smallest gap per candidate.
    people = np.asarray(people_xy_m, dtype=np.float64)
    present = np.asarray(people_present, dtype=bool)
    if people.shape[1]:
        velocity = np.nan_to_num(np.asarray(people_velocity_mps, dtype=np.float64))
        ahead = np.nan_to_num(people)[:, None] + k_s[None, :, None, None] * velocity[:, None]
        centre = np.linalg.norm(robot[:, :, :, None, :] - ahead[:, None], axis=-1)  # N,C,K,P
        gap = np.where(present[:, None, None, :], centre - c.body_radii_m, np.inf)
        gap_m = gap.min(axis=(2, 3))
    else:
        gap_m = np.full((n, n_moving + 1), np.inf)

    # Walls: the simulator's wall stop along each moving candidate's whole travel.
    into_wall = np.zeros((n, n_moving + 1), dtype=bool)
    if obstacle_map is not None and n:
        wanted = travel[:, :n_moving, -1].reshape(-1)
        _, blocked = wall_stop(
            obstacle_map,
            np.repeat(xy, n_moving, axis=0),
            unit[:, :n_moving].reshape(-1, 2),
            wanted,
            margin_m=c.wall_margin_m,
        )
        into_wall[:, :n_moving] = blocked.reshape(n, n_moving)

    valid = (gap_m >= c.clearance_margin_m) & ~into_wall
    # Progress: the goal distance gained, summed over the predicted steps (sooner is better),
    # relative to walking straight at the goal at the person's speed.
    gained_m = goal_m[:, None, None] - np.linalg.norm(goal[:, None, None, :] - robot, axis=-1)
    best_m = np.minimum(v0[:, None] * k_s[None, :], goal_m[:, None]).sum(axis=1)  # (N,)
    progress = gained_m.sum(axis=2) / np.maximum(best_m, 1e-9)[:, None]
    score = (
        c.progress_weight * progress
        - c.heading_weight * np.abs(np.degrees(offset_c))[None, :] / 90.0
        + c.clearance_weight * np.minimum(gap_m, c.clearance_cap_m) / c.clearance_cap_m
    )
    # Standing still is never scored: it is the fallback when every move is rejected.
    score = np.where(valid, score, -np.inf)
    score[:, n_moving] = -np.inf
    fallback = np.where(into_wall, -np.inf, np.where(np.isfinite(gap_m), gap_m, 1e9))
    choice = np.where(np.isfinite(score).any(axis=1), score.argmax(axis=1), fallback.argmax(axis=1))
    return Plan(
        heading_rad=heading,
        speed_mps=speed,
        gap_m=gap_m,
        into_wall=into_wall,
        valid=valid,
        score=score,
        choice=choice,
    )


class DWAPolicy:
    """The ``dwa`` row: :func:`plan` on the true positions and velocities of the people and the
    static map (privileged); v0 is the replaced person's mean speed."""

    name = "dwa"

    def __init__(self, config: DWAConfig | None = None):
        self.config = config or DWAConfig()
        self._speeds = PersonSpeeds()

    def reset(self, n_episodes: int) -> None:
        pass

    def act(self, observation: Observation) -> Action:
        obs = observation
        n = len(obs.robot_xy_m)
        heading_deg, speed_mps = np.zeros(n), np.zeros(n)
        rows = np.nonzero(np.asarray(obs.active, dtype=bool))[0]
        if len(rows) == 0:
            return Action(heading_deg=heading_deg, speed_mps=speed_mps)
        xy = np.asarray(obs.robot_xy_m, dtype=np.float64)[rows]
        goal = np.asarray(obs.goal_xy_m, dtype=np.float64)[rows]
        p = plan(
            self.config,
            xy,
            goal,
            self._speeds(obs)[rows],
            obs.dt_s,
            np.asarray(obs.people_xy_m)[rows],
            np.asarray(obs.people_velocity_mps)[rows],
            np.asarray(obs.people_present)[rows],
            obs.scene.obstacle_map,
        )
        pick = np.arange(len(rows)), p.choice
        goal_m = np.linalg.norm(goal - xy, axis=1)
        heading_deg[rows] = np.mod(np.degrees(p.heading_rad[pick]), 360.0)
        speed_mps[rows] = np.minimum(p.speed_mps[pick], goal_m / obs.dt_s)
        return Action(heading_deg=heading_deg, speed_mps=speed_mps)
