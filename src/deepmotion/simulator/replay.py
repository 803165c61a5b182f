"""The replay simulator: robots replace recorded people while everyone else replays the data.

A batch of N independent episodes advances in one call: robot ``i`` starts at person
``person_ids[i]``'s first position and frame, its goal is that person's last position, and the
other people appear, move and vanish as recorded (they do not react to the robot). Between
annotated frames nothing is interpolated; after the recording ends nobody else is there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.simulator.encoding import build_state, encode_target, heading_to_unit
from deepmotion.simulator.lidar import LidarConfig, people_around, scan_batch, scene_walls
from deepmotion.simulator.policy import Action, Observation
from deepmotion.simulator.raycast import cast_rays


@dataclass(frozen=True)
class SimConfig:
    """Simulator settings (SPEC section 2). Times in seconds, lengths in metres."""

    lidar_range_m: float = 30.0
    n_beams: int = 360
    robot_radius_m: float = 0.2
    person_radius_m: float = 0.2
    goal_tolerance_m: float = 0.5
    max_steps: int = 400
    max_speed_mps: float = 2.5
    # Extra clearance the wall stop keeps between the robot's centre and an obstacle pixel.
    # 0 (default): the map marks where a person's centre cannot be, as the ETH annotations
    # (centres of people) already come within a body radius of the drawn obstacles.
    wall_margin_m: float = 0.0

    def __post_init__(self) -> None:
        if self.max_steps <= 0 or self.goal_tolerance_m < 0 or self.max_speed_mps <= 0:
            raise DeepMotionError(
                f"SimConfig needs max_steps > 0, goal_tolerance_m >= 0, max_speed_mps > 0: {self}"
            )

    @property
    def lidar(self) -> LidarConfig:
        return LidarConfig(
            n_beams=self.n_beams, range_m=self.lidar_range_m, person_radius_m=self.person_radius_m
        )


END_RUNNING, END_GOAL, END_TIMEOUT = "running", "goal", "timeout"


def people_gaps_m(
    scene: Scene, frames: np.ndarray, xy_m: np.ndarray, exclude: np.ndarray, config: SimConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Who is near robots at ``xy_m`` (N, 2) at ``frames`` (N,), leaving out ``exclude`` (N,).

    Returns ids (N, P) with -1 where nobody is, and gaps (N, P) in metres: centre distance minus
    both radii (<= 0 is a contact), ``inf`` where nobody is. Not floored at 0.
    """
    ids, people_xy = scene.frame_table.lookup(frames)
    present = (ids >= 0) & (ids != np.asarray(exclude)[:, None])
    centre = np.linalg.norm(people_xy - xy_m[:, None, :], axis=-1)
    gap = np.where(present, centre - config.robot_radius_m - config.person_radius_m, np.inf)
    return np.where(present, ids, -1), gap


@dataclass
class EpisodeRecord:
    """What happened in one episode: the robot's path, contacts, and how it ended."""

    scene: str
    person_id: int
    path_xy_m: np.ndarray  # (T + 1, 2), start included
    human_xy_m: np.ndarray  # (M, 2), the person's recorded track
    contacts: int  # contact events with people (a lasting contact counts once per person)
    wall_contacts: int  # contact events with static obstacles
    min_gap_m: float  # smallest robot-person gap (centres minus both radii, floored at 0)
    end: str  # "goal" or "timeout"
    steps: int
    gaps_m: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))


class ReplayBatch:
    """N episodes of the replay simulator, stepped together.

    >>> batch = ReplayBatch(scene, [3, 7, 12])          # doctest: +SKIP
    >>> obs = batch.reset()
    >>> while not batch.done:
    ...     obs = batch.step(policy.act(obs))
    >>> records = batch.records()
    """

    def __init__(
        self, scene: Scene, person_ids: list[int] | np.ndarray, config: SimConfig | None = None
    ):
        self.scene = scene
        self.config = config or SimConfig()
        ids = np.asarray(person_ids, dtype=np.int64).reshape(-1)
        tracks = [scene.track(pid) for pid in ids]
        short = [t.person_id for t in tracks if len(t) < 2]
        if short:
            raise DeepMotionError(
                f"scene {scene.name!r}: people {short} have a single annotated position; "
                "an episode needs a start and a different goal frame"
            )
        self.person_ids = ids
        self._tracks = tracks
        self.start_frames = np.array([t.frames[0] for t in tracks], dtype=np.int64)
        self.goal_xy_m = np.array([t.goal_xy_m for t in tracks], dtype=np.float64).reshape(-1, 2)
        self._walls = scene_walls(scene)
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
        self.xy_m = np.array([t.start_xy_m for t in self._tracks], dtype=np.float64).reshape(-1, 2)
        self.velocity_mps = np.zeros((n, 2))
        self.active = np.ones(n, dtype=bool)
        self.end = np.full(n, END_RUNNING, dtype=object)
        self.steps = np.zeros(n, dtype=np.int64)
        self.contacts = np.zeros(n, dtype=np.int64)
        self.wall_contacts = np.zeros(n, dtype=np.int64)
        self._in_contact: set[tuple[int, int]] = set()
        self._at_wall = np.zeros(n, dtype=bool)
        self._paths = [[xy.copy()] for xy in self.xy_m]
        self._gaps = [[] for _ in range(n)]
        self._scan = self._scan_now(np.arange(n))
        self._scan_prev = self._scan.copy()
        self._record_contacts(np.arange(n))
        self._check_goal(np.arange(n))
        return self.observation()

    def frames(self) -> np.ndarray:
        return self.start_frames + self.t * self.scene.frame_step

    def _scan_now(self, idx: np.ndarray) -> np.ndarray:
        people_xy, present = people_around(self.scene, self.frames()[idx], self.person_ids[idx])
        return scan_batch(self._walls, self.xy_m[idx], people_xy, present, self.config.lidar)

    def observation(self) -> Observation:
        frames = self.frames()
        ids, people_xy = self.scene.frame_table.lookup(frames)
        present = (ids >= 0) & (ids != self.person_ids[:, None])
        target = encode_target(self.xy_m, self.goal_xy_m)
        return Observation(
            state=build_state(self._scan_prev, self._scan, target),
            robot_xy_m=self.xy_m.copy(),
            robot_velocity_mps=self.velocity_mps.copy(),
            goal_xy_m=self.goal_xy_m,
            people_xy_m=people_xy,
            people_velocity_mps=self.scene.frame_table.velocities(frames),
            people_present=present,
            active=self.active.copy(),
            step=self.t,
            dt_s=self.scene.dt_s,
            scene=self.scene,
            person_ids=self.person_ids,
        )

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
        speed = np.clip(speed[idx], 0.0, self.config.max_speed_mps)
        direction = heading_to_unit(heading[idx])
        wanted_m = speed * self.scene.dt_s
        moved_m, blocked = self.wall_stop(self.xy_m[idx], direction, wanted_m)
        new_xy = self.xy_m[idx] + moved_m[:, None] * direction
        self.velocity_mps[idx] = (new_xy - self.xy_m[idx]) / self.scene.dt_s
        self.xy_m[idx] = new_xy
        self.wall_contacts[idx] += blocked & ~self._at_wall[idx]
        self._at_wall[idx] = blocked
        self.t += 1
        self.steps[idx] += 1
        for i in idx:
            self._paths[i].append(self.xy_m[i].copy())
        self._scan_prev[idx] = self._scan[idx]
        self._scan[idx] = self._scan_now(idx)
        self._record_contacts(idx)
        self._check_goal(idx)
        timed_out = self.active & (self.steps >= self.config.max_steps)
        self.end[timed_out] = END_TIMEOUT
        self.active &= ~timed_out
        return self.observation()

    def wall_stop(
        self, xy_m: np.ndarray, direction: np.ndarray, wanted_m: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """How far each move may go before touching a static obstacle, and which were stopped.

        A robot whose centre already lies on an obstacle pixel (possible only where the data
        starts a person there) moves freely until it is out.
        """
        margin = self.config.wall_margin_m
        free_m = cast_rays(xy_m, direction, self._walls, wanted_m + margin + 1e-9) - margin
        blocked = free_m < wanted_m
        inside = self.scene.obstacle_map.is_occupied(xy_m)
        blocked &= ~inside
        moved = np.where(blocked, np.maximum(free_m - 1e-6, 0.0), wanted_m)
        return moved, blocked

    def _record_contacts(self, idx: np.ndarray) -> None:
        ids, gap = people_gaps_m(
            self.scene, self.frames()[idx], self.xy_m[idx], self.person_ids[idx], self.config
        )
        nearest = gap.min(axis=1) if gap.shape[1] else np.full(len(idx), np.inf)
        touching = gap <= 0
        now = {(int(idx[r]), int(ids[r, c])) for r, c in zip(*np.nonzero(touching), strict=True)}
        for i, _pid in now - self._in_contact:
            self.contacts[i] += 1
        stepped = set(idx.tolist())
        self._in_contact = {p for p in self._in_contact if p[0] not in stepped} | now
        for row, i in enumerate(idx):
            self._gaps[i].append(max(float(nearest[row]), 0.0))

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
    def records(self) -> list[EpisodeRecord]:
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
                    min_gap_m=float(gaps.min())
                    if len(gaps) and np.isfinite(gaps.min())
                    else float("inf"),
                    end=str(self.end[i]),
                    steps=int(self.steps[i]),
                    gaps_m=gaps,
                )
            )
        return out
