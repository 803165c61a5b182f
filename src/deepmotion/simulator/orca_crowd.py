"""The ORCA crowd (``SimConfig(crowd="orca")``): the reactive crowd's people moved by ORCA.

Who enters, when and where, their goals and when they leave are the reactive crowd's
(:func:`deepmotion.simulator.crowd.plan_crowd`, :class:`SimulatedCrowd`); only the walking
differs: optimal reciprocal collision avoidance (van den Berg et al. 2011) through ``pyrvo``
(Python bindings of RVO2, ``pip install 'deepmotion[orca]'``).

* Each episode its own RVO2 agents (robots of different episodes never meet), stepped one
  episode after the other in one RVO2 simulator per scene and thread (:class:`_Solver`: RVO2
  takes a tenth of a second and more to process a scene's walls, and cannot remove agents):
  agent 0 the robot, agents 1..K the episode's present people; agents not in use, and the
  robot when its episode has ended, are parked far away, each at its own spot, where nobody
  sees them.
* Every step the present people get the position and velocity of the crowd's state (the
  RVO2 simulator holds no state of its own between steps, so a crowd can be cloned),
  a preferred velocity towards their goal at their recorded speed (``Scene.person_speed_mps``;
  slowed so as to stop on the goal) and the reactive crowd's speed cap.
* The robot is an agent of its radius placed at its position at the start of the step, with
  its actual move of the step as its velocity and preferred velocity: the people see it as a
  person of its size and speed (and, ORCA being reciprocal, expect it to take half of the
  avoidance). Whatever ORCA would make of the robot's own velocity is ignored.
* The walls are the obstacle map's occupied pixels merged into rectangles
  (:func:`wall_polygons`), RVO2 polygon obstacles. ORCA keeps the person's disc out of them (a
  body radius more than the map's rule for centres).
* ``OrcaConfig.substeps`` RVO2 steps per simulator step, the robot moved along its move and
  the preferred velocities renewed between them.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, fields
from threading import get_ident
from typing import Any

import numpy as np

from deepmotion.data.obstacles import ObstacleMap
from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.crowd import CrowdConfig, CrowdPlan, SimulatedCrowd

# Where agents not present wait: far from any scene, 100 m apart (beyond neighbor_dist_m).
_PARK_M = 1.0e7
_PARK_GAP_M = 100.0


@dataclass(frozen=True)
class OrcaConfig:
    """RVO2's agent settings for the people (lengths in m, times in s): ``neighbor_dist_m``
    and ``max_neighbors``: whom an agent takes into account; ``time_horizon_s``: how far ahead
    it avoids other agents (the robot included); ``time_horizon_obst_s``: the same for walls;
    ``substeps``: RVO2 steps per simulator step; ``margin_m``: added to every person's radius
    (the simulator's ``person_radius_m``), a personal space (0, as tuned on the training
    scenes: people may come to touching); ``robot_margin_m``: added to the robot's
    (``robot_radius_m``): ORCA stops at exactly touching and, expecting the robot to take half
    of the avoidance, a little inside it when the robot does not (not tuned: no recording has
    a robot). Speeds, goals and leaving are the reactive crowd's (:class:`CrowdConfig`). The
    defaults are ``deepmotion crowd tune --crowd orca``'s choice (docs/crowd.md)."""

    neighbor_dist_m: float = 5.0
    max_neighbors: int = 10
    time_horizon_s: float = 2.0
    time_horizon_obst_s: float = 1.0
    substeps: int = 1
    margin_m: float = 0.0
    robot_margin_m: float = 0.05

    def __post_init__(self) -> None:
        numbers = [getattr(self, f.name) for f in fields(self)]
        if (
            not all(math.isfinite(v) and v >= 0 for v in numbers)
            or self.substeps < 1
            or self.time_horizon_s <= 0
            or self.time_horizon_obst_s <= 0
            or self.neighbor_dist_m >= _PARK_GAP_M
        ):
            raise DeepMotionError(
                "OrcaConfig needs finite numbers >= 0, substeps >= 1, time horizons > 0 and "
                f"neighbor_dist_m < {_PARK_GAP_M:g}: {self}"
            )


def load_pyrvo() -> Any:
    """The ``pyrvo`` module, or a one-line error naming the extra that installs it."""
    try:
        import pyrvo
    except ImportError:
        raise DeepMotionError(
            "the ORCA crowd (--crowd orca) needs pyrvo: pip install 'deepmotion[orca]'"
        ) from None
    return pyrvo


def orca_available() -> bool:
    """True when ``pyrvo`` can be imported (the ``orca`` extra is installed)."""
    try:
        load_pyrvo()
    except DeepMotionError:
        return False
    return True


_POLYGONS: weakref.WeakKeyDictionary[ObstacleMap, list[list[tuple[float, float]]]] = (
    weakref.WeakKeyDictionary()
)


def wall_polygons(obstacle_map: ObstacleMap) -> list[list[tuple[float, float]]]:
    """The occupied pixels as world polygons, counter-clockwise (RVO2's order): runs of a row
    merged with the identical runs of the rows below them into rectangles. Cached per map."""
    polygons = _POLYGONS.get(obstacle_map)
    if polygons is not None:
        return polygons
    occupied = np.asarray(obstacle_map.occupied, dtype=bool)
    open_runs: dict[tuple[int, int], int] = {}  # (first col, last col + 1) -> first row
    boxes: list[tuple[int, int, int, int]] = []  # row0, row1 (excl), col0, col1 (excl)
    for r in range(occupied.shape[0] + 1):
        runs: set[tuple[int, int]] = set()
        if r < occupied.shape[0]:
            padded = np.concatenate([[False], occupied[r], [False]]).astype(np.int8)
            edges = np.flatnonzero(np.diff(padded))
            runs = {(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)}
        for run in [k for k in open_runs if k not in runs]:
            boxes.append((open_runs.pop(run), r, *run))
        for run in runs - open_runs.keys():
            open_runs[run] = r
    polygons = []
    for r0, r1, c0, c1 in sorted(boxes):
        corners = np.array(
            [[r0 - 0.5, c0 - 0.5], [r0 - 0.5, c1 - 0.5], [r1 - 0.5, c1 - 0.5], [r1 - 0.5, c0 - 0.5]]
        )
        xy = obstacle_map.pixel_to_world(corners)
        x, y = xy[:, 0], xy[:, 1]
        if np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)) < 0:  # clockwise: reverse
            xy = xy[::-1]
        polygons.append([(float(a), float(b)) for a, b in xy])
    _POLYGONS[obstacle_map] = polygons
    return polygons


def _parked(agent: int) -> tuple[float, float]:
    return (_PARK_M + _PARK_GAP_M * agent, _PARK_M)


class _Solver:
    """One RVO2 simulator with a scene's walls, shared by every episode and crowd of the scene
    (processing the walls takes a tenth of a second and more): the crowds hold the state, and
    an episode's step writes its people into agents 1..K (agent 0 is the robot) and parks the
    agents a previous use left."""

    def __init__(self, rvo_module: Any, walls: list, orca: OrcaConfig, sim: SimConfig, h_s: float):
        self.rvo = rvo_module.RVOSimulator()
        self.rvo.set_time_step(h_s)
        self.rvo.set_agent_defaults(
            orca.neighbor_dist_m,
            orca.max_neighbors,
            orca.time_horizon_s,
            orca.time_horizon_obst_s,
            sim.person_radius_m + orca.margin_m,
            sim.max_speed_mps,
        )
        robot = self.rvo.add_agent(_parked(0))
        self.rvo.set_agent_radius(robot, sim.robot_radius_m + orca.robot_margin_m)
        for polygon in walls:
            self.rvo.add_obstacle(polygon)
        if walls:
            self.rvo.process_obstacles()
        self.agents = 1
        self.used = 1

    def use(self, agents: int) -> None:
        """Make agents 0..``agents`` - 1 the ones in use: add what is missing, park the rest."""
        while self.agents < agents:
            self.rvo.add_agent(_parked(self.agents))
            self.agents += 1
        for agent in range(agents, self.used):
            self.rvo.set_agent_position(agent, _parked(agent))
            self.rvo.set_agent_velocity(agent, (0.0, 0.0))
            self.rvo.set_agent_pref_velocity(agent, (0.0, 0.0))
        self.used = agents


_SOLVERS: weakref.WeakKeyDictionary[Scene, dict[tuple, _Solver]] = weakref.WeakKeyDictionary()


def _solver(scene: Scene, orca: OrcaConfig, sim: SimConfig) -> _Solver:
    h_s = scene.dt_s / orca.substeps
    # One per thread too: crowds stepped in parallel threads must not share agents.
    key = (orca, sim.person_radius_m, sim.robot_radius_m, sim.max_speed_mps, h_s, get_ident())
    solvers = _SOLVERS.setdefault(scene, {})
    if key not in solvers:
        walls = [] if scene.obstacle_map.is_empty else wall_polygons(scene.obstacle_map)
        solvers[key] = _Solver(load_pyrvo(), walls, orca, sim, h_s)
    return solvers[key]


class OrcaCrowd(SimulatedCrowd):
    """N episodes' crowds moved by ORCA (module doc); the rest as :class:`SimulatedCrowd`."""

    def __init__(
        self,
        scene: Scene,
        plan: CrowdPlan,
        config: CrowdConfig,
        sim: SimConfig,
        orca: OrcaConfig | None = None,
    ):
        self.orca = orca or OrcaConfig()
        self._solver = _solver(scene, self.orca, sim)
        super().__init__(scene, plan, config, sim)

    def _move(
        self,
        present: np.ndarray,
        agent_row: np.ndarray,
        agent_col: np.ndarray,
        robot_xy_m: np.ndarray,
        robot_velocity_mps: np.ndarray,
        robot_present: np.ndarray,
    ) -> None:
        """One step of every episode with somebody present, one after the other in the
        scene's RVO2 simulator: set from the state, stepped ``substeps`` times, read back."""
        solver, rvo = self._solver, self._solver.rvo
        h_s = self.scene.dt_s / self.orca.substeps
        robot_xy = np.asarray(robot_xy_m, dtype=np.float64)
        robot_v = np.asarray(robot_velocity_mps, dtype=np.float64)
        robot_present = np.asarray(robot_present, dtype=bool)
        rows, starts = np.unique(agent_row, return_index=True)  # nonzero: grouped by row
        for row, cols in zip(rows, np.split(agent_col, starts[1:]), strict=True):
            agents = list(range(1, len(cols) + 1))
            solver.use(len(cols) + 1)
            xy = self.xy_m[row, cols]
            vel = self.velocity_mps[row, cols]
            goal = self.plan.goal_xy_m[row, cols]
            v0 = self.plan.v0_mps[row, cols]
            for agent, p, v, cap in zip(agents, xy, vel, self._vmax[row, cols], strict=True):
                rvo.set_agent_position(agent, (float(p[0]), float(p[1])))
                rvo.set_agent_velocity(agent, (float(v[0]), float(v[1])))
                rvo.set_agent_max_speed(agent, float(cap))
            start = xy.copy()
            for sub in range(self.orca.substeps):
                if robot_present[row]:
                    at = robot_xy[row] + robot_v[row] * (sub * h_s)
                    move = (float(robot_v[row, 0]), float(robot_v[row, 1]))
                    rvo.set_agent_position(0, (float(at[0]), float(at[1])))
                    rvo.set_agent_velocity(0, move)
                    rvo.set_agent_pref_velocity(0, move)
                else:
                    rvo.set_agent_position(0, _parked(0))
                    rvo.set_agent_velocity(0, (0.0, 0.0))
                    rvo.set_agent_pref_velocity(0, (0.0, 0.0))
                offset = goal - xy
                dist = np.linalg.norm(offset, axis=1)
                speed = np.minimum(v0, dist / h_s)
                pref = offset * (speed / np.maximum(dist, 1e-9))[:, None]
                for agent, w in zip(agents, pref, strict=True):
                    rvo.set_agent_pref_velocity(agent, (float(w[0]), float(w[1])))
                rvo.do_step()
                xy = np.array([rvo.get_agent_position(a).to_tuple() for a in agents])
            vel = np.array([rvo.get_agent_velocity(a).to_tuple() for a in agents])
            self.path_m[row, cols] += np.linalg.norm(xy - start, axis=1)
            self.xy_m[row, cols] = xy
            self.velocity_mps[row, cols] = vel
