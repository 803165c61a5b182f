"""The replay simulator: robots replace recorded people while everyone else replays the data.

A batch of N independent episodes advances in one call: robot ``i`` starts at person
``person_ids[i]``'s first position and frame, its goal is that person's last position, and the
other people appear, move and vanish as recorded (they do not react to the robot). Between
annotated frames nothing is interpolated; after the recording ends nobody else is there.

With ``SimConfig(crowd="reactive")`` (the social force model), ``crowd="power_law"`` (the same
with the time-to-collision power law) or ``crowd="orca"`` (ORCA) the
other people are simulated instead, one crowd per episode (:mod:`deepmotion.simulator.crowd`,
:mod:`deepmotion.simulator.orca_crowd`): they enter where and when the recording has them,
walk to their recorded goals and make way for the robot. The scans, contacts, gaps and the
privileged people fields of the observation then come from the simulated crowd, and each
record carries the robot's :class:`~deepmotion.simulator.accounting.Disturbance` (measured
against a robot-free twin of the same crowd, stepped alongside).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from deepmotion.data.scene import Scene, Track
from deepmotion.errors import DeepMotionError
from deepmotion.simulator.accounting import (
    END_GOAL,
    END_RUNNING,
    END_TIMEOUT,
    Disturbance,
    EpisodeRecord,
    PeopleContacts,
    WallEvents,
    nearby_people,
    nearest_gap_m,
    people_nearby,
    smallest_gap_m,
)
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.crowd import (
    CrowdConfig,
    SimulatedCrowd,
    disturbance,
    plan_crowd,
    waiting_for,
)
from deepmotion.simulator.crowd_models import crowd_model_of, new_crowd
from deepmotion.simulator.encoding import build_state, encode_target, heading_to_unit
from deepmotion.simulator.lidar import people_around, scan_batch, scene_walls
from deepmotion.simulator.orca_crowd import OrcaConfig
from deepmotion.simulator.policy import Action, Observation
from deepmotion.simulator.route import RouteMap
from deepmotion.simulator.trace import TraceRecorder
from deepmotion.simulator.walls import wall_stop


def check_episode_people(scene: Scene, person_ids: Sequence[int] | np.ndarray) -> list[Track]:
    """The tracks of ``person_ids``, or an error if one is not a usable person (an episode
    needs a start and a later goal: ``Scene.usable_people``)."""
    tracks = [scene.track(int(pid)) for pid in np.asarray(person_ids).reshape(-1)]
    usable = set(scene.usable_people)
    others = [f"{t.person_id} ({t.kind})" for t in tracks if not t.is_pedestrian]
    if others:
        raise DeepMotionError(
            f"scene {scene.name!r}: agents {', '.join(others)} are not pedestrians; only "
            "pedestrians are replaced by the robot (the others are moving obstacles)"
        )
    short = [t.person_id for t in tracks if t.person_id not in usable]
    if short:
        raise DeepMotionError(
            f"scene {scene.name!r}: people {short} have a single annotated position; "
            "an episode needs a start and a different goal frame"
        )
    return tracks


def starts_at_goal(track: Track, config: SimConfig) -> bool:
    """Whether an episode replacing this person is over before its first step (the goal lies
    within the goal tolerance of the start: ``ReplayBatch.reset`` ends it as reached)."""
    distance_m = float(np.linalg.norm(track.goal_xy_m - track.start_xy_m))
    return distance_m <= config.goal_tolerance_m


class ReplayBatch:
    """N episodes of the replay simulator, stepped together.

    >>> batch = ReplayBatch(scene, [3, 7, 12])          # doctest: +SKIP
    >>> obs = batch.reset()
    >>> while not batch.done:
    ...     obs = batch.step(policy.act(obs))
    >>> records = batch.records()

    ``lidar_caster="fast"`` casts the static map with the fast caster (``LidarConfig.caster``:
    a table built once per map; each beam the exact one from an origin moved at most 5 mm
    sideways); the default ``"exact"`` gives the scans every table was made with.
    """

    def __init__(
        self,
        scene: Scene,
        person_ids: list[int] | np.ndarray,
        config: SimConfig | None = None,
        *,
        crowd_model: CrowdConfig | None = None,
        orca_model: OrcaConfig | None = None,
        end_at_goal: bool = True,
        trace: TraceRecorder | None = None,
        lidar_caster: str = "exact",
    ):
        self.scene = scene
        # Filled with every state of every episode when given (deepmotion.simulator.trace).
        self._trace = trace
        # False: episodes end only at the step limit or as step_to says (recorded tracks).
        self.end_at_goal = bool(end_at_goal)
        self.config = config or SimConfig()
        # The LiDAR: config's, its static map cast by ``lidar_caster`` ("exact", the default
        # every table was made with, or "fast": LidarConfig.caster).
        self.lidar = dataclasses.replace(self.config.lidar, caster=lidar_caster)
        # The simulated crowd's parameters (its rules for every model, its forces for
        # "reactive" and "power_law"; by default the mode's own, crowd_model_of), and ORCA's
        # (config.crowd == "orca" only).
        mode = self.config.crowd if self.config.simulated_crowd else "reactive"
        self.crowd_model = crowd_model or crowd_model_of(mode)
        self.orca_model = orca_model
        ids = np.asarray(person_ids, dtype=np.int64).reshape(-1)
        tracks = check_episode_people(scene, ids)
        self.person_ids = ids
        self._tracks = tracks
        self.start_frames = np.array([t.frames[0] for t in tracks], dtype=np.int64)
        self.goal_xy_m = np.array([t.goal_xy_m for t in tracks], dtype=np.float64).reshape(-1, 2)
        self._walls = scene_walls(scene)
        self._route = RouteMap(scene, self.goal_xy_m) if self.config.route else None
        self.reset()

    # ------------------------------------------------------------------ state
    @property
    def n(self) -> int:
        return len(self.person_ids)

    @property
    def done(self) -> bool:
        return not self.active.any()

    def reset(self) -> Observation:
        n = self.n
        self.t = 0
        # The step at which each row's episode began (0; later for a row given a new episode
        # by restart_rows).
        self._t0 = np.zeros(n, dtype=np.int64)
        self.xy_m = np.array([t.start_xy_m for t in self._tracks], dtype=np.float64).reshape(-1, 2)
        self.velocity_mps = np.zeros((n, 2))
        self.active = np.ones(n, dtype=bool)
        self.end = np.full(n, END_RUNNING, dtype=object)
        self.steps = np.zeros(n, dtype=np.int64)
        self._contacts = PeopleContacts(n)
        self._walls_hit = WallEvents(n)
        self._paths = [[xy.copy()] for xy in self.xy_m]
        self._gaps = [[] for _ in range(n)]
        self._crowd: SimulatedCrowd | None = None
        self._free: SimulatedCrowd | None = None
        self._disturbance: list[Disturbance] | None = None
        if self.config.simulated_crowd:
            plan = plan_crowd(
                self.scene,
                self.start_frames,
                self.person_ids,
                self.config.max_steps,
                self.crowd_model,
            )
            crowd = (self.config.crowd, self.scene, plan, self.crowd_model, self.config)
            self._crowd = new_crowd(*crowd, self.orca_model)
            self._free = new_crowd(*crowd, self.orca_model)
            self._crowd.observe_robot(self.xy_m, self.active)
        self._scan = self._scan_now(np.arange(n))
        self._scan_prev = self._scan.copy()
        self._record_contacts(np.arange(n))
        if self._trace is not None:
            self._trace.start(
                self.scene.name, self.person_ids, self.config.crowd, self.config.lidar_range_m
            )
            self._trace_state(self._trace, np.arange(n))
        if self.end_at_goal:
            self._check_goal(np.arange(n))
        return self.observation()

    def frames(self) -> np.ndarray:
        return self.start_frames + (self.t - self._t0) * self.scene.frame_step

    # ------------------------------------------------------------------ per-row restart
    def restart_rows(self, rows: np.ndarray, person_ids: Sequence[int] | np.ndarray) -> None:
        """Give rows ``rows`` new episodes (replacing ``person_ids``) from now on, the other
        rows going on as they were: each new episode is the one a fresh batch of that person
        would run (a vector env's autoreset). Replayed crowd only, no route and no trace
        (those keep per-batch state)."""
        if self._crowd is not None or self._route is not None or self._trace is not None:
            raise DeepMotionError(
                "restart_rows: only a replayed crowd without route or trace restarts rows"
            )
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        tracks = check_episode_people(self.scene, person_ids)
        if len(tracks) != len(rows):
            raise DeepMotionError(f"restart_rows: {len(rows)} rows but {len(tracks)} people")
        # New arrays: observations already returned hold the old ones.
        self.person_ids, self.goal_xy_m = self.person_ids.copy(), self.goal_xy_m.copy()
        for row, track in zip(rows.tolist(), tracks, strict=True):
            self._tracks[row] = track
            self.person_ids[row] = track.person_id
            self.start_frames[row] = track.frames[0]
            self.goal_xy_m[row] = track.goal_xy_m
            self.xy_m[row] = track.start_xy_m
            self._paths[row] = [self.xy_m[row].copy()]
            self._gaps[row] = []
        self._t0[rows] = self.t
        self.velocity_mps[rows] = 0.0
        self.active[rows] = True
        self.end[rows] = END_RUNNING
        self.steps[rows] = 0
        self._contacts.forget(rows)
        self._walls_hit.forget(rows)
        self._scan[rows] = self._scan_now(rows)
        self._scan_prev[rows] = self._scan[rows]
        self._record_contacts(rows)
        if self.end_at_goal:
            self._check_goal(rows)

    @property
    def crowd(self) -> SimulatedCrowd | None:
        """The simulated crowd (``crowd="reactive"``, ``"power_law"`` or ``"orca"``), None in
        replay."""
        return self._crowd

    def _scan_now(self, idx: np.ndarray) -> np.ndarray:
        if self._crowd is None:
            people_xy, present = people_around(self.scene, self.frames()[idx], self.person_ids[idx])
        else:
            _, people_xy, _, present = self._crowd.people(idx)
        if not self.config.lidar_sees_people:
            present = np.zeros_like(present)
        return scan_batch(self._walls, self.xy_m[idx], people_xy, present, self.lidar)

    def _trace_state(self, trace: TraceRecorder, idx: np.ndarray) -> None:
        """Hand the state of episodes ``idx`` to ``trace`` (the people present in the world,
        whether or not the LiDAR sees them)."""
        frames = self.frames()[idx]
        if self._crowd is None:
            ids, people_xy = self.scene.frame_table.lookup(frames)
            present = (ids >= 0) & (ids != self.person_ids[idx, None])
        else:
            ids, people_xy, _, present = self._crowd.people(idx)
        touching = np.array([self._gaps[i][-1] <= 0.0 for i in idx], dtype=bool)
        people = (ids, people_xy, present)
        trace.state(idx, frames, self.xy_m[idx], self._scan[idx], people, touching)

    def observation(self) -> Observation:
        frames = self.frames()
        if self._crowd is None:
            ids, people_xy = self.scene.frame_table.lookup(frames)
            present = (ids >= 0) & (ids != self.person_ids[:, None])
            people_v = self.scene.frame_table.velocities(frames)
        else:
            _, people_xy, people_v, present = self._crowd.people()
        shown = self.shown_goals()
        target = encode_target(self.xy_m, shown)
        return Observation(
            state=build_state(self._scan_prev, self._scan, target),
            robot_xy_m=self.xy_m.copy(),
            robot_velocity_mps=self.velocity_mps.copy(),
            goal_xy_m=shown,
            people_xy_m=people_xy,
            people_velocity_mps=people_v,
            people_present=present,
            active=self.active.copy(),
            step=self.t,
            dt_s=self.scene.dt_s,
            scene=self.scene,
            person_ids=self.person_ids,
            lidar_range_m=self.config.lidar_range_m,
        )

    def shown_goals(self) -> np.ndarray:
        """The goals (N, 2) the robots are shown: their goals, or with ``SimConfig.route``
        the route goals of the active robots (:mod:`deepmotion.simulator.route`)."""
        if self._route is None:
            return self.goal_xy_m
        shown = self.goal_xy_m.copy()
        rows = np.nonzero(self.active)[0]
        shown[rows] = self._route.route_goals(self.xy_m[rows], rows)
        return shown

    # ------------------------------------------------------------------ dynamics
    def step(self, action: Action) -> Observation:
        """Move every active robot by ``speed * dt`` along its heading, then advance time."""
        heading = np.asarray(action.heading_deg, dtype=np.float64).reshape(-1)
        speed = np.asarray(action.speed_mps, dtype=np.float64).reshape(-1)
        if heading.shape != (self.n,) or speed.shape != (self.n,):
            raise DeepMotionError(
                f"step: expected heading_deg and speed_mps of shape ({self.n},), "
                f"got {heading.shape} and {speed.shape}"
            )
        if not (np.isfinite(heading[self.active]).all() and np.isfinite(speed[self.active]).all()):
            raise DeepMotionError("step: a policy returned a non-finite heading or speed")
        idx = np.nonzero(self.active)[0]
        commanded = heading[idx], speed[idx]
        speed = np.clip(speed[idx], 0.0, self.config.max_speed_mps)
        direction = heading_to_unit(heading[idx])
        wanted_m = speed * self.scene.dt_s
        moved_m, blocked = wall_stop(
            self.scene.obstacle_map,
            self.xy_m[idx],
            direction,
            wanted_m,
            margin_m=self.config.wall_margin_m,
        )
        new_xy = self.xy_m[idx] + moved_m[:, None] * direction
        if self._trace is not None:
            self._trace.step(idx, *commanded, blocked)
        return self._move(idx, new_xy, blocked)

    def step_to(
        self,
        xy_m: np.ndarray,
        blocked: np.ndarray | None = None,
        *,
        reached: np.ndarray | None = None,
    ) -> Observation:
        """A scripted step: put every active robot at ``xy_m`` (N, 2), with no speed limit and
        no wall stop (replaying a recorded track). ``blocked`` (N,) marks the moves to count
        as wall contacts (default none); ``reached`` (N,) the episodes that end at the goal
        after this move (default: the goal tolerance, as for :meth:`step`)."""
        xy_m = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        if xy_m.shape != (self.n, 2) or not np.isfinite(xy_m[self.active]).all():
            raise DeepMotionError(f"step_to: expected finite positions of shape ({self.n}, 2)")
        idx = np.nonzero(self.active)[0]
        stopped = np.zeros(self.n, bool) if blocked is None else np.asarray(blocked, bool)
        if self._trace is not None:  # a scripted move: no command
            nan = np.full(len(idx), np.nan)
            self._trace.step(idx, nan, nan, stopped[idx])
        return self._move(idx, xy_m[idx].copy(), stopped[idx], reached=reached)

    def _move(
        self,
        idx: np.ndarray,
        new_xy: np.ndarray,
        blocked: np.ndarray,
        *,
        reached: np.ndarray | None = None,
    ) -> Observation:
        """Put the robots ``idx`` at ``new_xy``, step the crowds (simulated), advance time."""
        start_xy = self.xy_m.copy() if self._crowd is not None else None
        self.velocity_mps[idx] = (new_xy - self.xy_m[idx]) / self.scene.dt_s
        self.xy_m[idx] = new_xy
        self._walls_hit.update(idx, blocked)
        if self._crowd is not None and self._free is not None:
            # The crowds of running episodes, and of ended ones until their near people left.
            rows = self.active | waiting_for(self._crowd, self._free)
            self._crowd.step(start_xy, self.velocity_mps, self.active, rows)
            self._free.step(start_xy, self.velocity_mps, np.zeros(self.n, dtype=bool), rows)
            self._crowd.observe_robot(self.xy_m, self.active)
        self.t += 1
        self.steps[idx] += 1
        for i in idx:
            self._paths[i].append(self.xy_m[i].copy())
        self._scan_prev[idx] = self._scan[idx]
        self._scan[idx] = self._scan_now(idx)
        self._record_contacts(idx)
        if self._trace is not None:
            self._trace_state(self._trace, idx)
        if reached is None:
            if self.end_at_goal:
                self._check_goal(idx)
        else:
            hit = idx[np.asarray(reached, dtype=bool)[idx]]
            self.end[hit] = END_GOAL
            self.active[hit] = False
        timed_out = self.active & (self.steps >= self.config.max_steps)
        self.end[timed_out] = END_TIMEOUT
        self.active &= ~timed_out
        return self.observation()

    def _record_contacts(self, idx: np.ndarray) -> None:
        if self._crowd is None:
            near = people_nearby(
                self.scene, self.frames()[idx], self.xy_m[idx], self.person_ids[idx], self.config
            )
        else:
            ids, people_xy, _, present = self._crowd.people(idx)
            near = nearby_people(ids, people_xy, present, self.xy_m[idx], self.config)
        self._contacts.update(idx, near)
        for row, gap_m in zip(idx, nearest_gap_m(near.gap_m), strict=True):
            self._gaps[row].append(float(gap_m))

    @property
    def contacts(self) -> np.ndarray:
        """(N,) people contact events so far (centres within both radii)."""
        return self._contacts.body.count

    @property
    def close_contacts(self) -> np.ndarray:
        """(N,) close contact events so far (centres within ``config.close_contact_m``)."""
        return self._contacts.close.count

    @property
    def wall_contacts(self) -> np.ndarray:
        """(N,) wall contact events so far."""
        return self._walls_hit.count

    @property
    def nearest_gap_m(self) -> np.ndarray:
        """(N,) each episode's latest gap to the nearest person (floored at 0; inf: nobody)."""
        return np.array([gaps[-1] for gaps in self._gaps])

    def _check_goal(self, idx: np.ndarray) -> None:
        reached = (
            np.linalg.norm(self.xy_m[idx] - self.goal_xy_m[idx], axis=1)
            <= self.config.goal_tolerance_m
        )
        hit = idx[reached & self.active[idx]]
        self.end[hit] = END_GOAL
        self.active[hit] = False

    # ------------------------------------------------------------------ results
    def disturbance(self) -> list[Disturbance] | None:
        """Each episode's :class:`Disturbance` (reactive crowd; None in replay), measured once
        on copies of the crowds run on until the people near the robot have left."""
        if self._crowd is None or self._free is None:
            return None
        if self._disturbance is None:
            self._disturbance = disturbance(self._crowd, self._free)
        return self._disturbance

    def records(self) -> list[EpisodeRecord]:
        """One record per episode (in reactive mode with its :meth:`disturbance`)."""
        cost = self.disturbance()
        out = []
        for i, track in enumerate(self._tracks):
            gaps = np.array(self._gaps[i])
            out.append(
                EpisodeRecord(
                    scene=self.scene.name,
                    person_id=int(self.person_ids[i]),
                    path_xy_m=np.array(self._paths[i]),
                    human_xy_m=track.xy_m.copy(),
                    contacts=int(self.contacts[i]),
                    wall_contacts=int(self.wall_contacts[i]),
                    min_gap_m=smallest_gap_m(gaps),
                    end=str(self.end[i]),
                    steps=int(self.steps[i]),
                    gaps_m=gaps,
                    close_contacts=int(self.close_contacts[i]),
                    disturbance=None if cost is None else cost[i],
                )
            )
        return out
