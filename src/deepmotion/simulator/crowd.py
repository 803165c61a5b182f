"""The reactive crowd: the other people of an episode simulated by the social force model
(``CrowdConfig()``, ``CROWD_MODELS["social_force"]``, the default reactive crowd) or with the
time-to-collision power law (``CROWD_MODELS["power_law"]``, ``--crowd power_law``).

With ``SimConfig(crowd="reactive")`` the people around the robot are not replayed but
simulated, one crowd per episode of a batch (robots of different episodes never meet):

* **Who.** Everyone of the scene but the replaced person whose recorded track overlaps the
  episode's horizon, ``max_steps`` steps from its start frame (:func:`plan_crowd`).
* **Entering.** A person enters at their first annotated frame at or after the episode's start
  frame (people already walking when it starts enter at once, where the recording has them)
  at that annotated position with that annotated velocity, at the first step at or after
  that frame.
* **Walking.** Towards their recorded last position at their recorded preferred speed
  (``Scene.person_speed_mps``: recorded path length over recorded duration), driven by
  :func:`deepmotion.simulator.social_force.social_force` (the ``sfm`` baseline's forces, plus
  its sidestep term) with :class:`CrowdConfig`'s parameters: they avoid each other, the robot
  (a disc felt like a person while its episode runs) and the walls (the nearest obstacle
  point). Speeds are capped at ``max(max_speed_factor * v0, min_speed_cap_mps)`` and at the
  simulator's ``max_speed_mps``. Integrated as the ``sfm`` baseline is: ``substeps`` explicit
  Euler steps per step, the robot moved along its actual move within the step.
* **Leaving.** At their goal (centre within ``goal_tolerance_m``), at the latest
  ``overtime_s`` after their recorded last frame (a person held up or stuck). Someone whose
  start already lies within the tolerance of the goal (people standing, waiting) stays until
  their recorded last frame instead.

Everything is numpy over (episodes, people present, others): the present people are packed
into a dense (episodes, K) block every step, K the most people present in one episode.
:func:`disturbance` compares a crowd with its robot-free twin (the same plan, stepped with
no robot) after both have been run on until the people near the robot have left.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import weakref
from dataclasses import dataclass, fields

import numpy as np

from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.simulator.accounting import Disturbance
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.groups import group_attraction, recorded_spacing_m
from deepmotion.simulator.lidar import scene_walls
from deepmotion.simulator.power_law import PowerLawConfig, power_law_force
from deepmotion.simulator.social_force import SocialForceConfig, social_force

WAITING, PRESENT, GONE = 0, 1, 2
# The entry step of an empty slot (later than any episode; small enough not to overflow).
NEVER = 2**40
# The force parameters chosen by ``deepmotion crowd tune`` on the UCY scenes (zara01,
# students001; never the ETH test scenes), see docs/crowd.md: the sfm baseline's values but a
# stronger (A = 6 m/s^2 for 2.66) and much shorter-ranged (B = 0.1 m for 0.79) repulsion.
TUNED_FORCES = SocialForceConfig(person_a_mps2=6.0, person_b_m=0.1)
# The crowd models: the social force alone, or with the time-to-collision (power-law) term.
MODELS = ("social_force", "power_law")
# The power-law term's parameters when none are given: the paper's k = 1.5, tau0 = 3 s.
PAPER_POWER_LAW = PowerLawConfig()


@dataclass(frozen=True)
class CrowdConfig:
    """Settings of the reactive crowd. Lengths in m, times in s, speeds in m/s.

    ``forces`` are the social force parameters (:class:`SocialForceConfig`; ``person_d_m`` is
    the centre distance of two people touching, the robot's is ``robot_radius_m +
    person_radius_m``); ``sidestep_factor`` weighs the sidestep term (module doc of
    :mod:`deepmotion.simulator.social_force`); ``goal_tolerance_m``, ``overtime_s``: when a
    person leaves; ``min_speed_cap_mps``: the lowest speed cap (so that people who stand can
    still be pushed aside); ``wall_cutoff_m``: obstacle points farther than this exert no
    force; ``near_m``: the people who come within this centre distance of the robot count in
    its disturbance; ``neighbours``: each person feels their this many nearest others (and the
    robot), chosen at the start of every step; ``group_factor`` scales the repulsion between
    two people of the same annotated group (``Scene.groups``: they walk side by side);
    ``robot_in_group``: the robot counts in the group of the person it replaces (their
    companions walk beside it as they walked beside that person; False: a stranger to all);
    ``group_attraction_per_s2``: the pull (m/s^2 per m) that keeps a group member within their
    recorded distance to the group's centroid (:mod:`deepmotion.simulator.groups`; 0, the
    default: off, companions kept together only by walking to nearby goals); ``model``: ``"social_force"`` (the forces alone) or ``"power_law"`` (the forces plus the
    time-to-collision term of :mod:`deepmotion.simulator.power_law` with ``power_law``'s
    parameters, the robot felt as a disc of its size at its actual velocity).
    """

    forces: SocialForceConfig = TUNED_FORCES
    sidestep_factor: float = 0.5
    goal_tolerance_m: float = 0.5
    overtime_s: float = 30.0
    min_speed_cap_mps: float = 0.5
    wall_cutoff_m: float = 2.0
    near_m: float = 2.0
    neighbours: int = 10
    group_factor: float = 1.0
    robot_in_group: bool = True
    group_attraction_per_s2: float = 0.0
    model: str = "social_force"
    power_law: PowerLawConfig = PAPER_POWER_LAW

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise DeepMotionError(
                f"CrowdConfig.model must be one of {', '.join(MODELS)}, got {self.model!r}"
            )
        numbers = [getattr(self.forces, f.name) for f in fields(self.forces)]
        numbers += [getattr(self.power_law, f.name) for f in fields(self.power_law)]
        numbers += [
            getattr(self, f.name)
            for f in fields(self)
            if f.name not in ("forces", "power_law", "model")
        ]
        if (
            not all(math.isfinite(v) and v >= 0 for v in numbers)
            or self.forces.substeps < 1
            or self.neighbours < 1
            or self.forces.person_b_m <= 0
            or self.forces.obstacle_b_m <= 0
        ):
            raise DeepMotionError(
                "CrowdConfig needs finite numbers >= 0, substeps >= 1 and person_b_m, "
                f"obstacle_b_m > 0: {self}"
            )


# The power-law crowd chosen by ``deepmotion crowd tune --crowd power_law`` on UCY, SDD and
# Edinburgh scenes (docs/crowd.md): k = 0.5 m^2 (the paper's 1.5), the paper's tau0 = 3 s, each
# pair's push capped at 2 m/s^2 (early and gentle, not a late swerve), and no distance
# repulsion between people (A = 0; walls as before). ``--crowd power_law``; not the default
# reactive crowd: with no distance repulsion nothing breaks an exact head-on symmetry (the
# breaker ``head_on_sidestep`` does, but its tune on the same scenes kept it at 0).
TUNED_POWER_LAW = PowerLawConfig(k_m2=0.5, tau0_s=3.0, max_accel_mps2=2.0)


def _power_law_crowd() -> CrowdConfig:
    forces = dataclasses.replace(TUNED_FORCES, person_a_mps2=0.0)
    return CrowdConfig(model="power_law", forces=forces, power_law=TUNED_POWER_LAW)


# Each model's crowd: ``crowd calibrate --model``, ``crowd tune --model`` (its base).
CROWD_MODELS = {"social_force": CrowdConfig(), "power_law": _power_law_crowd()}
# Settings results.json records only when they are on (not at their default, off): a run
# without them records what it recorded before they existed.
_RECORDED_WHEN_ON = {"group_attraction_per_s2": 0.0}
_POWER_LAW_RECORDED_WHEN_ON = {"head_on_sidestep": 0.0}


def crowd_parameters(config: CrowdConfig) -> dict:
    """What results.json records of the crowd's parameters: all of them but the options that
    are off (:data:`_RECORDED_WHEN_ON`)."""
    out = dataclasses.asdict(config)
    for name, off in _RECORDED_WHEN_ON.items():
        if out[name] == off:
            del out[name]
    for name, off in _POWER_LAW_RECORDED_WHEN_ON.items():
        if out["power_law"][name] == off:
            del out["power_law"][name]
    return out


@dataclass(frozen=True, eq=False)
class _People:
    """A scene's people flattened once for :func:`plan_crowd`: per person (M,) id, first and
    last frame, goal (M, 2), preferred speed, group (an index into ``Scene.groups``, -1:
    none; a person listed in several groups belongs to the first) and recorded spacing in it
    (:func:`~deepmotion.simulator.groups.recorded_spacing_m`, NaN: none); per annotation (A,)
    a sort key (person rank, frame), frame, position and velocity."""

    ids: np.ndarray
    first: np.ndarray
    last: np.ndarray
    goal_xy_m: np.ndarray
    v0_mps: np.ndarray
    group: np.ndarray
    spacing_m: np.ndarray
    keys: np.ndarray
    frames: np.ndarray
    xy_m: np.ndarray
    velocity_mps: np.ndarray


_TABLES: weakref.WeakKeyDictionary[Scene, _People] = weakref.WeakKeyDictionary()
# Annotation keys are rank * _KEY + frame (frames are < 2**31).
_KEY = np.int64(2**31)


def _people(scene: Scene) -> _People:
    table = _TABLES.get(scene)
    if table is None:
        ids = np.array(scene.agents, dtype=np.int64)  # bikers, carts... walk in the crowd too
        tracks = [scene.tracks[int(p)] for p in ids]
        ranks = np.concatenate([np.full(len(t), r, np.int64) for r, t in enumerate(tracks)])
        frames = np.concatenate([t.frames for t in tracks]).astype(np.int64)
        rank = {int(p): r for r, p in enumerate(ids)}
        group = np.full(len(ids), -1, dtype=np.int64)
        for g, members in reversed(list(enumerate(scene.groups))):
            for p in members:
                if int(p) in rank:
                    group[rank[int(p)]] = g
        table = _People(
            ids=ids,
            first=np.array([t.frames[0] for t in tracks], dtype=np.int64),
            last=np.array([t.frames[-1] for t in tracks], dtype=np.int64),
            goal_xy_m=np.array([t.goal_xy_m for t in tracks], dtype=np.float64).reshape(-1, 2),
            v0_mps=np.array([scene.person_speed_mps(int(p)) for p in ids]),
            group=group,
            spacing_m=recorded_spacing_m(scene, ids, group),
            keys=ranks * _KEY + frames,
            frames=frames,
            xy_m=np.concatenate([t.xy_m for t in tracks]),
            velocity_mps=np.concatenate([t.velocity_mps for t in tracks]),
        )
        _TABLES[scene] = table
    return table


@dataclass(frozen=True)
class CrowdPlan:
    """Who is in each of N episodes' crowds and how they enter and leave, one column per
    person slot (Q): ``ids`` (N, Q) person ids (-1: an empty slot); ``enter_step`` (N, Q) the
    step at which each enters; ``start_xy_m``, ``start_velocity_mps`` and ``goal_xy_m``
    (N, Q, 2); ``v0_mps`` (N, Q) preferred speeds; ``leave_by_step`` (N, Q) the step at which
    each leaves at the latest; ``stay_until_step`` (N, Q) the first step at which each may
    leave at the goal; ``group`` (N, Q) each one's group (-1: none), ``group_spacing_m``
    (N, Q) their recorded distance to its centroid (NaN: none) and ``robot_group`` (N,) the
    group the robot is counted in (the replaced person's, with ``CrowdConfig.robot_in_group``;
    -1: none)."""

    ids: np.ndarray
    enter_step: np.ndarray
    start_xy_m: np.ndarray
    start_velocity_mps: np.ndarray
    goal_xy_m: np.ndarray
    v0_mps: np.ndarray
    leave_by_step: np.ndarray
    stay_until_step: np.ndarray
    group: np.ndarray
    group_spacing_m: np.ndarray
    robot_group: np.ndarray

    @property
    def n(self) -> int:
        return self.ids.shape[0]


def _steps_after(frames: np.ndarray, start: np.ndarray, frame_step: int) -> np.ndarray:
    """The first simulator step (from ``start``) at or after each frame (ceil division)."""
    return -((start - frames) // frame_step)


def plan_crowd(
    scene: Scene,
    start_frames: np.ndarray,
    exclude: np.ndarray,
    horizon_steps: int,
    config: CrowdConfig,
) -> CrowdPlan:
    """The crowds of episodes starting at ``start_frames`` (N,), each without person
    ``exclude`` (N,) (-1: nobody left out): everyone whose recorded track overlaps the
    ``horizon_steps`` steps after the start (module doc for the rules)."""
    table = _people(scene)
    start = np.asarray(start_frames, dtype=np.int64).reshape(-1, 1)
    exclude = np.asarray(exclude, dtype=np.int64).reshape(-1, 1)
    step = int(scene.frame_step)
    end = start + int(horizon_steps) * step
    chosen = (table.last[None] >= start) & (table.first[None] <= end) & (table.ids != exclude)
    width = int(chosen.sum(axis=1).max()) if chosen.size else 0
    order = np.argsort(~chosen, axis=1, kind="stable")[:, :width]  # (N, Q) person ranks
    used = np.take_along_axis(chosen, order, axis=1)
    entry_frame = np.maximum(start, table.first[order])
    row = np.searchsorted(table.keys, order * _KEY + entry_frame)
    row = np.minimum(row, len(table.keys) - 1)
    goal = table.goal_xy_m[order]
    start_xy = table.xy_m[row]
    overtime = int(round(config.overtime_s / scene.dt_s)) * step
    last = table.last[order]
    replaced = np.searchsorted(table.ids, exclude[:, 0])
    known = (replaced < len(table.ids)) & (
        table.ids[np.minimum(replaced, len(table.ids) - 1)] == exclude[:, 0]
    )
    robot_group = np.where(
        known & config.robot_in_group, table.group[np.minimum(replaced, len(table.ids) - 1)], -1
    )
    standing = np.linalg.norm(start_xy - goal, axis=-1) <= config.goal_tolerance_m
    return CrowdPlan(
        ids=np.where(used, table.ids[order], -1),
        enter_step=np.where(used, _steps_after(table.frames[row], start, step), NEVER),
        start_xy_m=start_xy,
        start_velocity_mps=table.velocity_mps[row],
        goal_xy_m=goal,
        v0_mps=table.v0_mps[order],
        leave_by_step=_steps_after(last + overtime, start, step),
        stay_until_step=np.where(standing, _steps_after(last, start, step), 0),
        group=np.where(used, table.group[order], -1),
        group_spacing_m=np.where(used, table.spacing_m[order], np.nan),
        robot_group=robot_group,
    )


class SimulatedCrowd:
    """N episodes' crowds (a :class:`CrowdPlan`), stepped together by :meth:`step`: who enters,
    who leaves and the bookkeeping, shared by every walking model; a subclass moves the people
    (:meth:`_move`: :class:`ReactiveCrowd`, the social force model;
    :class:`deepmotion.simulator.orca_crowd.OrcaCrowd`, ORCA).

    State per slot (N, Q): ``status`` (:data:`WAITING`, :data:`PRESENT`, :data:`GONE`),
    ``xy_m`` and ``velocity_mps`` (N, Q, 2), ``path_m`` walked so far, ``left_step`` (-1 while
    not gone), ``reached`` (left at the goal), ``min_robot_m`` the closest centre distance to
    the robot so far (:meth:`observe_robot`; ``inf``: never seen together).
    """

    def __init__(self, scene: Scene, plan: CrowdPlan, config: CrowdConfig, sim: SimConfig):
        self.scene = scene
        self.plan = plan
        self.config = config
        self.sim = sim
        self.t = 0
        shape = plan.ids.shape
        self.status = np.full(shape, WAITING, dtype=np.int8)
        self.xy_m = np.full(shape + (2,), np.nan)
        self.velocity_mps = np.zeros(shape + (2,))
        self.path_m = np.zeros(shape)
        self.left_step = np.full(shape, -1, dtype=np.int64)
        self.reached = np.zeros(shape, dtype=bool)
        self.min_robot_m = np.full(shape, np.inf)
        f = config.forces
        self._vmax = np.minimum(
            np.maximum(f.max_speed_factor * plan.v0_mps, config.min_speed_cap_mps),
            sim.max_speed_mps,
        )
        self._enter()

    def clone(self) -> SimulatedCrowd:
        """A copy of the state (scene, plan and settings shared) to be stepped on its own."""
        twin = copy.copy(self)
        for name in ("status", "xy_m", "velocity_mps", "path_m", "left_step", "reached"):
            setattr(twin, name, getattr(self, name).copy())
        twin.min_robot_m = self.min_robot_m.copy()
        return twin

    @property
    def present(self) -> np.ndarray:
        """(N, Q) who is in the scene now."""
        return self.status == PRESENT

    def _enter(self, rows: np.ndarray | None = None) -> None:
        new = (self.status == WAITING) & (self.plan.enter_step <= self.t)
        if rows is not None:
            new &= rows[:, None]
        self.status[new] = PRESENT
        self.xy_m[new] = self.plan.start_xy_m[new]
        v = self.plan.start_velocity_mps[new]
        speed = np.linalg.norm(v, axis=-1, keepdims=True)
        cap = self._vmax[new][:, None]
        self.velocity_mps[new] = v * np.minimum(1.0, cap / np.maximum(speed, 1e-9))

    def _leave(self, rows: np.ndarray) -> None:
        here = self.present & rows[:, None]
        at_goal = np.linalg.norm(np.nan_to_num(self.xy_m - self.plan.goal_xy_m), axis=-1)
        reached = here & (at_goal <= self.config.goal_tolerance_m)
        reached &= self.t >= self.plan.stay_until_step
        late = here & ~reached & (self.t >= self.plan.leave_by_step)
        gone = reached | late
        self.status[gone] = GONE
        self.left_step[gone] = self.t
        self.reached |= reached

    def step(
        self,
        robot_xy_m: np.ndarray,
        robot_velocity_mps: np.ndarray,
        robot_present: np.ndarray,
        rows: np.ndarray | None = None,
    ) -> None:
        """Advance the crowds by one step. The robots start at ``robot_xy_m`` (N, 2) and move
        at ``robot_velocity_mps`` (N, 2) during the step; ``robot_present`` (N,) says which
        are there (felt by the people). ``rows`` (N,) bool: the episodes to step (default
        all); the others are left as they are (for crowds nobody looks at any more)."""
        stepped = np.ones(self.plan.n, bool) if rows is None else np.asarray(rows, bool)
        present = self.present & stepped[:, None]
        agent_row, agent_col = np.nonzero(present)
        if len(agent_row):
            self._move(present, agent_row, agent_col, robot_xy_m, robot_velocity_mps, robot_present)
        self.t += 1
        self._leave(stepped)
        self._enter(stepped)

    def _move(
        self,
        present: np.ndarray,
        agent_row: np.ndarray,
        agent_col: np.ndarray,
        robot_xy_m: np.ndarray,
        robot_velocity_mps: np.ndarray,
        robot_present: np.ndarray,
    ) -> None:
        """Move the M people ``present`` (N, Q) (at ``agent_row``, ``agent_col``) by one step:
        update ``xy_m``, ``velocity_mps`` and ``path_m`` of those slots."""
        raise NotImplementedError

    def observe_robot(self, robot_xy_m: np.ndarray, robot_present: np.ndarray) -> None:
        """Keep each person's closest centre distance to the robots at ``robot_xy_m`` (N, 2)
        where ``robot_present`` (N,)."""
        seen = self.present & np.asarray(robot_present, dtype=bool)[:, None]
        dist = np.linalg.norm(self.xy_m - np.asarray(robot_xy_m)[:, None, :], axis=-1)
        self.min_robot_m = np.where(seen, np.fmin(self.min_robot_m, dist), self.min_robot_m)

    def people(
        self, rows: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The people present in episodes ``rows`` (default all), packed: ids (R, K) (-1 where
        nobody), positions and velocities (R, K, 2) (NaN where nobody) and presence (R, K)."""
        rows = np.arange(self.plan.n) if rows is None else np.asarray(rows, dtype=np.int64)
        present = self.present[rows]
        k = int(present.sum(axis=1).max()) if present.size else 0
        order = np.argsort(~present, axis=1, kind="stable")[:, :k]
        live = np.take_along_axis(present, order, axis=1)
        ids = np.where(live, np.take_along_axis(self.plan.ids[rows], order, axis=1), -1)
        xy = np.take_along_axis(self.xy_m[rows], order[..., None], axis=1)
        vel = np.take_along_axis(self.velocity_mps[rows], order[..., None], axis=1)
        xy = np.where(live[..., None], xy, np.nan)
        vel = np.where(live[..., None], vel, np.nan)
        return ids, xy, vel, live


class ReactiveCrowd(SimulatedCrowd):
    """The crowds moved by the social force model (module doc)."""

    def __init__(self, scene: Scene, plan: CrowdPlan, config: CrowdConfig, sim: SimConfig):
        walls = scene_walls(scene)
        self._tree = walls.tree if len(walls) else None
        super().__init__(scene, plan, config, sim)

    def _neighbours(
        self, present: np.ndarray, agent_row: np.ndarray, agent_col: np.ndarray, robot_present
    ) -> _Neighbours:
        """The M people ``present`` (N, Q) packed per episode into a block (N, K + 1), the
        robot column K, and each one's ``neighbours`` nearest others of its episode (chosen by
        centre distance now) and its episode's robot (:class:`_Neighbours`)."""
        c, f = self.config, self.config.forces
        m = len(agent_row)
        counts = present.sum(axis=1)
        k = int(counts.max())
        pos = (np.cumsum(present, axis=1) - 1)[agent_row, agent_col]
        live = np.arange(k)[None, :] < counts[:, None]
        xy = self.xy_m[agent_row, agent_col]
        block = np.full((self.plan.n, k + 1, 2), np.nan)
        block[agent_row, pos] = xy
        dist = np.linalg.norm(block[agent_row, :k] - xy[:, None, :], axis=-1)  # (M, K)
        dist = np.where(live[agent_row], dist, np.inf)
        dist[np.arange(m), pos] = np.inf  # not oneself
        if k > c.neighbours:
            near = np.argpartition(dist, c.neighbours - 1, axis=1)[:, : c.neighbours]
        else:
            near = np.broadcast_to(np.arange(k), (m, k))
        near_present = np.isfinite(np.take_along_axis(dist, near, axis=1))
        robot_present = np.asarray(robot_present, dtype=bool)[agent_row]
        others_present = np.concatenate([near_present, robot_present[:, None]], axis=1)
        columns = np.concatenate([near, np.full((m, 1), k)], axis=1)  # (M, L + 1)
        d = np.full(columns.shape[1], f.person_d_m)
        d[-1] = self.sim.robot_radius_m + self.sim.person_radius_m
        # Companions (the same annotated group) mind each other less.
        group = np.full((self.plan.n, k + 1), -1, dtype=np.int64)
        group[agent_row, pos] = self.plan.group[agent_row, agent_col]
        group[:, k] = self.plan.robot_group
        mine = self.plan.group[agent_row, agent_col][:, None]
        together = (group[agent_row[:, None], columns] == mine) & (mine >= 0)
        return _Neighbours(k, pos, block, columns, others_present, d, together)

    def _move(
        self,
        present: np.ndarray,
        agent_row: np.ndarray,
        agent_col: np.ndarray,
        robot_xy_m: np.ndarray,
        robot_velocity_mps: np.ndarray,
        robot_present: np.ndarray,
    ) -> None:
        """The social force step of the M people ``present`` (N, Q) (at ``agent_row``,
        ``agent_col``): each feels its ``neighbours`` nearest others of its episode (chosen at
        the start of the step) and its episode's robot; with ``group_attraction_per_s2``, its
        companions' pull (:mod:`deepmotion.simulator.groups`)."""
        c, f = self.config, self.config.forces
        nb = self._neighbours(present, agent_row, agent_col, robot_present)
        k, pos, block, columns, others_present = nb.k, nb.pos, nb.block, nb.columns, nb.present
        weight = np.where(nb.together, c.group_factor, 1.0)
        xy = self.xy_m[agent_row, agent_col]
        start = xy.copy()
        vel = self.velocity_mps[agent_row, agent_col]
        goal = self.plan.goal_xy_m[agent_row, agent_col]
        v0 = self.plan.v0_mps[agent_row, agent_col]
        vmax = self._vmax[agent_row, agent_col][:, None]
        robot_xy = np.asarray(robot_xy_m, dtype=np.float64)
        robot_v = np.asarray(robot_velocity_mps, dtype=np.float64)
        anticipate = c.model == "power_law"
        if anticipate:
            velocity_block = np.zeros((self.plan.n, k + 1, 2))
            velocity_block[:, k] = robot_v
        attract = c.group_attraction_per_s2 > 0
        if attract:
            companions = nb.together & others_present
            spacing = self.plan.group_spacing_m[agent_row, agent_col]
        h_s = self.scene.dt_s / f.substeps
        for sub in range(f.substeps):
            block[agent_row, pos] = xy
            block[:, k] = robot_xy + robot_v * (sub * h_s)
            others = block[agent_row[:, None], columns]
            acc = social_force(
                f,
                xy,
                vel,
                goal,
                v0,
                others,
                others_present,
                self._tree,
                people_d_m=nb.d_m[None, :],
                people_weight=weight,
                sidestep=c.sidestep_factor,
                wall_cutoff_m=c.wall_cutoff_m,
            )
            if anticipate:
                velocity_block[agent_row, pos] = vel
                acc = acc + power_law_force(
                    c.power_law,
                    xy,
                    vel,
                    others,
                    velocity_block[agent_row[:, None], columns],
                    others_present,
                    nb.d_m[None, :],
                    weight=weight,
                )
            if attract:
                acc = acc + group_attraction(
                    xy, others, companions, spacing, c.group_attraction_per_s2
                )
            vel = vel + h_s * acc
            speed = np.linalg.norm(vel, axis=1, keepdims=True)
            vel = vel * np.minimum(1.0, vmax / np.maximum(speed, 1e-9))
            xy = xy + h_s * vel
        self.path_m[agent_row, agent_col] += np.linalg.norm(xy - start, axis=1)
        self.xy_m[agent_row, agent_col] = xy
        self.velocity_mps[agent_row, agent_col] = vel


@dataclass(frozen=True, eq=False)
class _Neighbours:
    """What one step of :class:`ReactiveCrowd` feels, for its M moving people: ``k`` the most
    present in an episode; ``pos`` (M,) each one's column in ``block`` (N, K + 1, 2), the
    packed positions, the robot's in column K; ``columns`` (M, L + 1) each one's nearest
    others' columns, then the robot's; ``present`` (M, L + 1) which of those are there;
    ``d_m`` (L + 1,) the touching distance of each; ``together`` (M, L + 1) companions."""

    k: int
    pos: np.ndarray
    block: np.ndarray
    columns: np.ndarray
    present: np.ndarray
    d_m: np.ndarray
    together: np.ndarray


def waiting_for(with_robot: SimulatedCrowd, free: SimulatedCrowd) -> np.ndarray:
    """(N,) the episodes with somebody who came near the robot (``CrowdConfig.near_m``) and
    has not left yet in one of the two crowds: those whose crowds must still be stepped."""
    near = with_robot.min_robot_m <= with_robot.config.near_m
    return ((near & (with_robot.status != GONE)) | (near & (free.status != GONE))).any(axis=1)


def run_on(with_robot: SimulatedCrowd, free: SimulatedCrowd, max_steps: int) -> None:
    """Step both crowds (one plan, one clock) with no robot, only the episodes of
    :func:`waiting_for`, until nobody is waited for, for at most ``max_steps`` steps."""
    n = with_robot.plan.n
    zeros, nobody = np.zeros((n, 2)), np.zeros(n, dtype=bool)
    for _ in range(max_steps):
        rows = waiting_for(with_robot, free)
        if not rows.any():
            return
        with_robot.step(zeros, zeros, nobody, rows)
        free.step(zeros, zeros, nobody, rows)


def disturbance(with_robot: SimulatedCrowd, free: SimulatedCrowd) -> list[Disturbance]:
    """Each episode's :class:`Disturbance`: the near people's paths and times in
    ``with_robot`` minus theirs in ``free`` (the same plan without the robot), after both were
    run on (:func:`run_on`, on copies: the two crowds are left as they are) until the near
    people have left.

    Each person's path and time run to their exact goal: the metres walked until leaving plus
    the straight distance left to the goal then (at most ``goal_tolerance_m`` for those who
    left at it), and the time in the scene plus that distance at their preferred speed (at
    least ``min_speed_cap_mps``). Without this, leaving anywhere within the tolerance would
    add up to a step's walk (0.5 m, 0.4 s) of noise to each comparison."""
    with_robot, free = with_robot.clone(), free.clone()
    c = with_robot.config
    near = with_robot.min_robot_m <= c.near_m
    horizon = int(with_robot.plan.leave_by_step[near].max()) - with_robot.t if near.any() else 0
    run_on(with_robot, free, max(horizon, 0) + 1)
    dt = with_robot.scene.dt_s
    speed = np.maximum(with_robot.plan.v0_mps, c.min_speed_cap_mps)

    def to_goal(crowd: SimulatedCrowd) -> tuple[np.ndarray, np.ndarray]:
        """(N, Q) path (m) and time (s) from entering to the exact goal."""
        left_m = np.linalg.norm(np.nan_to_num(crowd.xy_m - crowd.plan.goal_xy_m), axis=-1)
        end = np.where(crowd.left_step >= 0, crowd.left_step, crowd.t)
        time_s = np.where(near, end - crowd.plan.enter_step, 0) * dt + left_m / speed
        return crowd.path_m + left_m, time_s

    path_r, time_r = to_goal(with_robot)
    path_f, time_f = to_goal(free)
    extra = np.where(near, path_r - path_f, 0.0).sum(axis=1)
    delay = np.where(near, time_r - time_f, 0.0).sum(axis=1)
    count = near.sum(axis=1)
    return [
        Disturbance(extra_path_m=float(e), delay_s=float(d), near_people=int(k))
        for e, d, k in zip(extra, delay, count, strict=True)
    ]
