"""Training samples of ``deepmotion_plus``: in the goal's frame, on, off and beside the path.

Three kinds of state, all ray-cast where the robot is (never copied from the recorded path):

* **recorded**: the robot on the person's recorded position at each step, with the scans of
  the person's last ``history`` positions; label: the person's next move.
* **perturbed**: the same steps with the robot displaced by up to ``radius_m`` (its whole
  history displaced alike, scans ray-cast from the displaced positions); label: a recovery
  towards the person's recorded position ``lookahead_steps`` ahead, at the person's speed there.
* **rollout**: states the policy itself reached in closed loop (``rollout_samples``), with
  the same recovery label from the nearest point of the person's path (DAgger without an
  expert: the recording is the expert).

With many scenes, :func:`sample_steps` draws a budget of each scene's recorded steps instead of
taking every one, favouring the hard ones (a person near, a turn away from the goal bearing);
recorded and perturbed states are then built for the drawn steps only.

Every state also gets perception labels, read from the recording: for each pooled beam of the
current scan (``beam_pool`` beams, their nearest return), whether that return lies on a person
and that person's next velocity (the step the replay will take), along and across the beam.
:func:`clearance_labels` gives what the clearance the network derives from them should be
(the smallest gap to any replayed person over the next steps, for each heading and speed): it
is for checks and diagnostics, not trained on.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from deepmotion.data.scene import Scene, Track
from deepmotion.simulator.constants import LIDAR_RANGE_M
from deepmotion.simulator.encoding import N_BINS, direction_bin
from deepmotion.simulator.lidar import LidarConfig, people_around, scan_batch, scene_walls
from deepmotion.simulator.samples import STILL_SPEED_MPS

KIND_RECORDED, KIND_PERTURBED, KIND_ROLLOUT = 0, 1, 2


@dataclass(frozen=True)
class LabelConfig:
    """How states are made and labelled. Lengths in metres, speeds in m/s."""

    history: int = 4
    lidar_range_m: float = LIDAR_RANGE_M
    person_radius_m: float = 0.2
    robot_radius_m: float = 0.2
    radius_m: float = 0.5  # perturbations: the largest displacement
    lookahead_steps: int = 3  # recovery labels aim this many steps ahead on the path
    beam_pool: int = 4  # perception labels per group of this many beams
    hit_tolerance_m: float = 0.05  # a return this close to a person's disc is on the person
    view_range_m: float | None = None  # the network's view (PlusConfig.view_range_m)
    # the robot knows its map (PlusConfig.known_map): every state's scans are cast with the
    # returns the static map explains taken out, as the network reads them in closed loop
    known_map: bool = False
    # clearance_labels (checks only): heading bins, speed levels, horizon, clip
    collision_bins: int = 90
    speed_levels_mps: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0)
    horizon_steps: int = 3
    max_clearance_m: float = 1.5

    @property
    def contact_m(self) -> float:
        return self.robot_radius_m + self.person_radius_m

    @property
    def seen_range_m(self) -> float:
        """Returns nearer than this are what the network sees: only they can be people."""
        if self.view_range_m is None:
            return self.lidar_range_m
        return min(self.lidar_range_m, self.view_range_m)

    @property
    def lidar(self) -> LidarConfig:
        return LidarConfig(range_m=self.lidar_range_m, person_radius_m=self.person_radius_m)


@dataclass(frozen=True)
class PlusSamples:
    """S goal-frame training states with their labels."""

    scans_m: np.ndarray  # (S, history, 360) float32, goal frame (beam 0 at the goal), newest first
    # (S, history - 1, 2) float32: the robot's velocities after each earlier scan (its last
    # moves / dt), goal frame, newest first
    velocities_mps: np.ndarray
    goal_distance_m: np.ndarray  # (S,) float32
    direction_bin: np.ndarray  # (S,) int64, label relative to the goal bearing
    speed_mps: np.ndarray  # (S,) float32, label
    person: np.ndarray  # (S, 360 / beam_pool) bool: the pooled beam's return is on a person
    person_velocity_mps: np.ndarray  # (S, 360 / beam_pool, 2) float32: along, across the beam
    nearest_gap_m: np.ndarray  # (S,) float32, gap to the nearest person now (inf: nobody)
    kind: np.ndarray  # (S,) int8: KIND_RECORDED, KIND_PERTURBED or KIND_ROLLOUT
    xy_m: np.ndarray  # (S, 2) where the robot is (world frame)
    goal_bin: np.ndarray  # (S,) int64 direction bin of the goal (world frame)
    frame: np.ndarray  # (S,) int64 dataset frame
    person_id: np.ndarray  # (S,) int64 the person the robot replaces
    scene: np.ndarray  # (S,) scene names

    def __len__(self) -> int:
        return len(self.speed_mps)

    def take(self, rows: np.ndarray) -> PlusSamples:
        return PlusSamples(*(getattr(self, f)[rows] for f in self.__dataclass_fields__))


def concatenate(parts: list[PlusSamples]) -> PlusSamples:
    parts = [p for p in parts if len(p)]
    fields = PlusSamples.__dataclass_fields__
    return PlusSamples(*(np.concatenate([getattr(p, f) for p in parts]) for f in fields))


def mirrored(samples: PlusSamples, beam_pool: int) -> PlusSamples:
    """The states seen in a mirror: each goal-frame scene reflected across the centre of
    pooled beam 0, ``(beam_pool - 1) / 2`` degrees from the goal bearing, so that every
    pooled beam lands on a pooled beam (beam ``b`` -> ``beam_pool - 1 - b``, pooled beam
    ``k`` -> ``-k``, heading bin ``r`` -> ``beam_pool - 2 - r``, the robot's velocities
    reflected, the people's across-beam velocities negated). A mirrored crowd is one people
    could walk in; the goal moves ``beam_pool - 2`` degrees (2 at the default pool) within
    the direction it is in. The world-frame fields (``xy_m``, ``goal_bin``, ...) are left as
    they are: training reads only the goal-frame ones."""
    beams = np.mod(beam_pool - 1 - np.arange(N_BINS), N_BINS)
    n_pooled = N_BINS // beam_pool
    pooled = np.mod(-np.arange(n_pooled), n_pooled)
    # a reflection across the direction a is diag(1, -1), then a rotation by 2 a
    twice_axis = np.radians(float(beam_pool - 1))
    c, s = np.cos(twice_axis), np.sin(twice_axis)
    vx, vy = samples.velocities_mps[..., 0], -samples.velocities_mps[..., 1]
    velocities = np.stack([c * vx - s * vy, s * vx + c * vy], axis=-1).astype(np.float32)
    person_velocity = samples.person_velocity_mps[:, pooled] * np.array([1.0, -1.0], np.float32)
    return dataclasses.replace(
        samples,
        scans_m=samples.scans_m[..., beams],
        velocities_mps=velocities,
        direction_bin=np.mod(beam_pool - 2 - samples.direction_bin, N_BINS),
        person=samples.person[:, pooled],
        person_velocity_mps=person_velocity,
    )


def goal_frame(scans_world: np.ndarray, goal_bin: np.ndarray) -> np.ndarray:
    """Rotate (S, K, 360) world-frame scans so that beam 0 is the goal bin (S,): exact."""
    index = np.mod(np.arange(N_BINS)[None, :] + goal_bin[:, None], N_BINS)
    return np.take_along_axis(scans_world, index[:, None, :], axis=2)


def _scan(
    scene: Scene, xy: np.ndarray, frames: np.ndarray, owner: np.ndarray, config: LabelConfig
) -> np.ndarray:
    people_xy, present = people_around(scene, frames, owner)
    walls = scene_walls(scene)
    scans = scan_batch(walls, xy, people_xy, present, config.lidar, known_map=config.known_map)
    return scans.astype(np.float32)


def nearest_gaps(
    scene: Scene, xy: np.ndarray, frames: np.ndarray, owner: np.ndarray, config: LabelConfig
) -> np.ndarray:
    """Gap (S,) in metres from robots at ``xy`` to the nearest other person (inf: nobody)."""
    people_xy, present = people_around(scene, frames, owner)
    centre = np.linalg.norm(np.nan_to_num(people_xy, nan=1e9) - xy[:, None, :], axis=-1)
    gap = np.where(present, centre - config.contact_m, np.inf)
    return (gap.min(axis=1) if gap.shape[1] else np.full(len(xy), np.inf)).astype(np.float32)


def clearance_labels(
    scene: Scene,
    xy: np.ndarray,
    frames: np.ndarray,
    owner: np.ndarray,
    goal_bin: np.ndarray,
    config: LabelConfig,
    *,
    chunk: int = 256,
) -> np.ndarray:
    """(S, collision_bins, levels) float16: the smallest gap (m, clipped to
    ``[0, max_clearance_m]``) to a replayed person over the next ``horizon_steps`` steps when
    walking straight along each pooled beam's direction (its centre, goal frame) at each speed
    level."""
    n_bins, levels = config.collision_bins, np.asarray(config.speed_levels_mps)
    pool = N_BINS // n_bins
    rel_deg = np.arange(n_bins) * pool + (pool - 1) / 2  # the pooled beams' centres
    out = np.empty((len(xy), n_bins, len(levels)), dtype=np.float16)
    for lo in range(0, len(xy), chunk):
        sl = slice(lo, lo + chunk)
        angle = np.radians(goal_bin[sl, None] + rel_deg[None, :])  # (c, bins)
        unit = np.stack([np.cos(angle), np.sin(angle)], axis=-1)  # (c, bins, 2)
        gap = np.full((len(xy[sl]), n_bins, len(levels)), config.max_clearance_m)
        for k in range(1, config.horizon_steps + 1):
            people_xy, present = people_around(scene, frames[sl] + k * scene.frame_step, owner[sl])
            if people_xy.shape[1] == 0:
                continue
            step_m = levels * scene.dt_s * k  # (L,)
            robot = xy[sl, None, None, :] + unit[:, :, None, :] * step_m[None, None, :, None]
            others = np.nan_to_num(people_xy, nan=1e9)[:, None, None, :, :]  # (c,1,1,P,2)
            dist = np.linalg.norm(robot[:, :, :, None, :] - others, axis=-1)  # (c,bins,L,P)
            dist = np.where(present[:, None, None, :], dist, np.inf)
            gap = np.minimum(gap, dist.min(axis=-1) - config.contact_m)
        out[sl] = np.clip(gap, 0.0, config.max_clearance_m)
    return out


def forward_velocities(scene: Scene) -> np.ndarray:
    """(F, P, 2) velocities aligned with ``scene.frame_table``: each person's next step
    ``(l_{t+1} - l_t) / dt`` (the last position keeps the step before; NaN as padding)."""
    table = scene.frame_table
    out = np.full(table.xy_m.shape, np.nan)
    for pid, track in scene.tracks.items():
        if len(track) < 2:
            out_v = np.zeros((1, 2))
        else:
            dt = np.diff(track.frames) / scene.frame_step * scene.dt_s
            steps = np.diff(track.xy_m, axis=0) / dt[:, None]
            out_v = np.vstack([steps, steps[-1:]])
        rows = np.searchsorted(table.frames, track.frames)
        cols = np.argmax(table.ids[rows] == pid, axis=1)
        out[rows, cols] = out_v
    return out


def _pooled_beam_units(goal_bin: np.ndarray, pool: int) -> tuple[np.ndarray, np.ndarray]:
    """World unit vectors (S, nb, 2) along and across each pooled beam's centre direction."""
    centre = np.arange(N_BINS // pool) * pool + (pool - 1) / 2
    rad = np.radians(centre[None, :] + goal_bin[:, None])
    along = np.stack([np.cos(rad), np.sin(rad)], axis=-1)
    return along, np.stack([-along[..., 1], along[..., 0]], axis=-1)


def perception_labels(
    scene: Scene,
    xy: np.ndarray,
    frames: np.ndarray,
    owner: np.ndarray,
    scan_goal_frame_m: np.ndarray,
    goal_bin: np.ndarray,
    config: LabelConfig,
    people_velocities: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per pooled beam of the current scans (S, 360), goal frame: whether its nearest return
    lies on a person's disc (within ``hit_tolerance_m``), and that person's next velocity
    (m/s) along and across the pooled beam's centre direction (0 where no person)."""
    pool, nb = config.beam_pool, N_BINS // config.beam_pool
    people_velocities = (
        forward_velocities(scene) if people_velocities is None else people_velocities
    )
    groups = scan_goal_frame_m.reshape(len(xy), nb, pool)
    nearest = np.argmin(groups, axis=2) + np.arange(nb)[None, :] * pool  # goal-frame beam
    range_m = np.take_along_axis(scan_goal_frame_m, nearest, axis=1)
    rad = np.radians(nearest + goal_bin[:, None])  # beam k points at k degrees (world)
    ends = xy[:, None, :] + range_m[..., None] * np.stack([np.cos(rad), np.sin(rad)], axis=-1)
    pos, found = scene.frame_table.rows(frames)
    ids = np.where(found[:, None], scene.frame_table.ids[pos], -1)
    present = (ids >= 0) & (ids != owner[:, None])
    centres = np.nan_to_num(scene.frame_table.xy_m[pos], nan=1e9)
    person = np.zeros((len(xy), nb), bool)
    velocity = np.zeros((len(xy), nb, 2), np.float32)
    if ids.shape[1] == 0:
        return person, velocity
    dist = np.linalg.norm(ends[:, :, None, :] - centres[:, None, :, :], axis=-1)  # (S, nb, P)
    dist = np.where(present[:, None, :], dist, np.inf)
    who = np.argmin(dist, axis=2)
    closest = np.take_along_axis(dist, who[..., None], axis=2)[..., 0]
    person = (closest <= config.person_radius_m + config.hit_tolerance_m) & (
        range_m < config.seen_range_m
    )
    v = np.nan_to_num(people_velocities[pos][np.arange(len(xy))[:, None], who])  # (S, nb, 2)
    along, across = _pooled_beam_units(goal_bin, pool)
    velocity[..., 0] = np.where(person, (v * along).sum(-1), 0.0)
    velocity[..., 1] = np.where(person, (v * across).sum(-1), 0.0)
    return person, velocity


def _perception(
    scene: Scene,
    xy: np.ndarray,
    frames: np.ndarray,
    owner: np.ndarray,
    scan_goal_frame_m: np.ndarray,
    goal_bin: np.ndarray,
    config: LabelConfig,
    people_velocities: np.ndarray,
) -> dict[str, np.ndarray]:
    person, velocity = perception_labels(
        scene, xy, frames, owner, scan_goal_frame_m, goal_bin, config, people_velocities
    )
    return {"person": person, "person_velocity_mps": velocity}


def _labels_towards(
    xy: np.ndarray, target_xy: np.ndarray, speed_mps: np.ndarray, goal_bin: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Relative direction bins towards ``target_xy`` and the speeds, (S,) each."""
    world = direction_bin(target_xy - xy)
    return np.mod(world - goal_bin, N_BINS).astype(np.int64), speed_mps.astype(np.float32)


def rotate_to_goal_frame(vectors: np.ndarray, goal_bin: np.ndarray) -> np.ndarray:
    """World vectors (S, ..., 2) rotated by minus the goal bin (degrees), float32."""
    a = np.radians(-goal_bin.astype(np.float64)).reshape((-1,) + (1,) * (vectors.ndim - 2))
    c, s = np.cos(a), np.sin(a)
    x, y = vectors[..., 0], vectors[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1).astype(np.float32)


def moves_from(history_xy: np.ndarray) -> np.ndarray:
    """The moves (S, history - 1, 2) between consecutive positions of (S, history, 2) histories
    (newest first): ``xy[t] - xy[t - 1]``, zero where the history repeats its first position."""
    return history_xy[:, :-1] - history_xy[:, 1:]


def _history_rows(n: int, history: int) -> np.ndarray:
    """(n, history) indices t, t-1, ... clamped at 0 (the first scan repeats, as at reset)."""
    t = np.arange(n)[:, None] - np.arange(history)[None, :]
    return np.maximum(t, 0)


def _track_speed_to(
    track: Track, start: np.ndarray, ahead: np.ndarray, dt_s: float, frame_step: int
) -> np.ndarray:
    """The person's mean speed (m/s) between their points ``start`` and ``ahead`` (indices)."""
    length = np.linalg.norm(track.xy_m[ahead] - track.xy_m[start], axis=1)
    steps = (track.frames[ahead] - track.frames[start]) / frame_step
    return np.where(steps > 0, length / np.maximum(steps, 1e-9) / dt_s, 0.0)


def _finish(
    scene: Scene,
    xy: np.ndarray,
    frames: np.ndarray,
    owner: np.ndarray,
    goal_xy: np.ndarray,
    scans_world: np.ndarray,
    moves_world: np.ndarray,
    direction_world: np.ndarray,
    speed: np.ndarray,
    kind: int,
    config: LabelConfig,
    people_velocities: np.ndarray,
) -> PlusSamples:
    goal_bin = direction_bin(goal_xy - xy)
    return PlusSamples(
        scans_m=goal_frame(scans_world, goal_bin),
        velocities_mps=rotate_to_goal_frame(moves_world / scene.dt_s, goal_bin),
        goal_distance_m=np.linalg.norm(goal_xy - xy, axis=1).astype(np.float32),
        direction_bin=np.mod(direction_world - goal_bin, N_BINS).astype(np.int64),
        speed_mps=speed.astype(np.float32),
        **_perception(
            scene,
            xy,
            frames,
            owner,
            goal_frame(scans_world[:, :1], goal_bin)[:, 0],
            goal_bin,
            config,
            people_velocities,
        ),
        nearest_gap_m=nearest_gaps(scene, xy, frames, owner, config),
        kind=np.full(len(xy), kind, np.int8),
        xy_m=np.asarray(xy, dtype=np.float64),
        goal_bin=goal_bin.astype(np.int64),
        frame=np.asarray(frames, dtype=np.int64),
        person_id=np.asarray(owner, dtype=np.int64),
        scene=np.full(len(xy), scene.name),
    )


def usable_tracks(scene: Scene, person_ids: list[int]) -> list[Track]:
    """The tracks of ``person_ids`` that are usable (``Scene.usable_people``), in that order."""
    usable = set(scene.usable_people)  # once: the property builds a new list at every call
    return [scene.track(p) for p in person_ids if p in usable]


# Which steps of each person to build states of: {person id: sorted step indices}; None: all.
Steps = dict[int, np.ndarray]


def _recorded_moves(track: Track, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Each step's speed (m/s) and direction bin of the person's next move; a still step
    keeps the previous step's direction (the goal's on a first step)."""
    velocity = (
        np.diff(track.xy_m, axis=0)
        / (np.diff(track.frames) / scene.frame_step * scene.dt_s)[:, None]
    )
    speed = np.linalg.norm(velocity, axis=1)
    direction = direction_bin(velocity)
    for t in np.nonzero(speed < STILL_SPEED_MPS)[0]:
        direction[t] = direction[t - 1] if t > 0 else direction_bin(track.goal_xy_m - track.xy_m[0])
    return speed, direction


def step_difficulty(
    scene: Scene,
    person_ids: list[int],
    config: LabelConfig,
    *,
    near_gap_m: float,
    turn_deg: float,
) -> dict[int, np.ndarray]:
    """Per person, each recorded step's difficulty (S,): 1, plus 1 with another person within
    ``near_gap_m`` (gap), plus 1 when the next move turns ``turn_deg`` or more from the goal
    bearing (the states the loss weighs more). Cheap: no ray is cast."""
    out = {}
    for track in usable_tracks(scene, person_ids):
        n = len(track) - 1
        _, direction = _recorded_moves(track, scene)
        goal_bin = direction_bin(track.goal_xy_m - track.xy_m[:n])
        rel = np.mod(direction - goal_bin, N_BINS)
        turn = np.minimum(rel, N_BINS - rel) >= turn_deg
        owner = np.full(n, track.person_id)
        near = nearest_gaps(scene, track.xy_m[:n], track.frames[:n], owner, config) <= near_gap_m
        out[track.person_id] = 1.0 + near + turn
    return out


def sample_steps(
    difficulty: dict[int, np.ndarray], n_steps: int, rng: np.random.Generator
) -> Steps:
    """``n_steps`` of the steps (all of them if there are fewer), drawn without replacement
    with probability proportional to their difficulty (:func:`step_difficulty`)."""
    people = list(difficulty)
    weights = np.concatenate([difficulty[p] for p in people]) if people else np.zeros(0)
    owner = np.concatenate([np.full(len(difficulty[p]), k) for k, p in enumerate(people)] or [[]])
    index = np.concatenate([np.arange(len(difficulty[p])) for p in people] or [[]])
    if len(weights) > n_steps:
        pick = rng.choice(len(weights), n_steps, replace=False, p=weights / weights.sum())
    else:
        pick = np.arange(len(weights))
    return {
        p: np.sort(index[pick][owner[pick] == k]).astype(np.int64) for k, p in enumerate(people)
    }


def _scans_at(scene: Scene, track: Track, rows: np.ndarray, config: LabelConfig) -> np.ndarray:
    """The scans (*rows.shape, 360) at the track's positions ``rows``, each cast once."""
    need, inverse = np.unique(rows, return_inverse=True)
    owner = np.full(len(need), track.person_id)
    scans = _scan(scene, track.xy_m[need], track.frames[need], owner, config)
    return scans[inverse.reshape(rows.shape)]


def recorded_samples(
    scene: Scene, person_ids: list[int], config: LabelConfig, steps: Steps | None = None
) -> PlusSamples:
    """Every step (or the ``steps`` drawn, :func:`sample_steps`) of every person, on their
    recorded positions (people with < 2 positions give none). A still step keeps the previous
    step's direction (the goal's on a first step)."""
    tracks = usable_tracks(scene, person_ids)
    people_velocities = forward_velocities(scene)
    parts = []
    for track in tracks:
        n = len(track) - 1
        t = np.arange(n) if steps is None else steps.get(track.person_id, np.zeros(0, np.int64))
        if len(t) == 0:
            continue
        owner = np.full(len(track), track.person_id)
        rows = _history_rows(n, config.history)[t]
        speed, direction = _recorded_moves(track, scene)
        goal = np.repeat(track.goal_xy_m[None], len(t), axis=0)
        parts.append(
            _finish(
                scene,
                track.xy_m[t],
                track.frames[t],
                owner[t],
                goal,
                _scans_at(scene, track, rows, config),
                moves_from(track.xy_m[rows]),
                direction[t],
                speed[t],
                KIND_RECORDED,
                config,
                people_velocities,
            )
        )
    return concatenate(parts)


def perturbed_samples(
    scene: Scene,
    person_ids: list[int],
    copies: int,
    rng: np.random.Generator,
    config: LabelConfig,
    steps: Steps | None = None,
) -> PlusSamples:
    """``copies`` displaced versions of every recorded step, or of the ``steps`` drawn (see
    the module docstring).

    A displacement that puts the robot on an obstacle pixel or inside a person is drawn again
    (up to 4 times, then the copy is dropped).
    """
    tracks = usable_tracks(scene, person_ids)
    people_velocities = forward_velocities(scene)
    parts = []
    for track in tracks:
        n = len(track) - 1
        chosen = np.arange(n) if steps is None else steps.get(track.person_id, np.zeros(0, int))
        t = np.tile(chosen, copies)
        offset = np.zeros((len(t), 2))
        todo = np.ones(len(t), bool)
        for _ in range(4):
            k = int(todo.sum())
            if k == 0:
                break
            r = config.radius_m * np.sqrt(rng.random(k))
            a = rng.uniform(0.0, 2 * np.pi, k)
            offset[todo] = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
            xy = track.xy_m[t] + offset
            bad = scene.obstacle_map.is_occupied(xy) | (
                nearest_gaps(scene, xy, track.frames[t], np.full(len(t), track.person_id), config)
                <= 0
            )
            todo = bad
        keep = ~todo
        t, offset = t[keep], offset[keep]
        if len(t) == 0:
            continue
        rows = _history_rows(n, config.history)[t]  # (S, history) path indices
        hist_xy = track.xy_m[rows] + offset[:, None, :]
        hist_frames = track.frames[rows]
        owner = np.full(rows.size, track.person_id)
        scans = _scan(scene, hist_xy.reshape(-1, 2), hist_frames.reshape(-1), owner, config)
        scans = scans.reshape(len(t), config.history, N_BINS)
        xy = track.xy_m[t] + offset
        ahead = np.minimum(t + config.lookahead_steps, n)
        speed = _track_speed_to(track, t, ahead, scene.dt_s, scene.frame_step)
        direction = direction_bin(track.xy_m[ahead] - xy)
        goal = np.repeat(track.goal_xy_m[None], len(t), axis=0)
        parts.append(
            _finish(
                scene,
                xy,
                track.frames[t],
                np.full(len(t), track.person_id),
                goal,
                scans,
                moves_from(hist_xy),
                direction,
                speed,
                KIND_PERTURBED,
                config,
                people_velocities,
            )
        )
    return concatenate(parts)


def recovery_labels(
    track: Track, xy: np.ndarray, config: LabelConfig, dt_s: float, frame_step: int
) -> tuple[np.ndarray, np.ndarray]:
    """World direction bins (S,) and speeds (S,) from robot positions ``xy`` back onto the
    person's path: towards the point ``lookahead_steps`` after the nearest path point, at the
    person's speed between the two (towards the goal at the person's mean speed past the end)."""
    n = len(track) - 1
    d = np.linalg.norm(track.xy_m[None, :, :] - xy[:, None, :], axis=-1)
    nearest = np.argmin(d, axis=1)
    ahead = np.minimum(nearest + config.lookahead_steps, n)
    speed = _track_speed_to(track, nearest, ahead, dt_s, frame_step)
    at_end = nearest >= n
    if at_end.any():
        mean = np.linalg.norm(np.diff(track.xy_m, axis=0), axis=1).sum() / max(
            (track.frames[-1] - track.frames[0]) / frame_step * dt_s, 1e-9
        )
        remaining = np.linalg.norm(track.goal_xy_m - xy[at_end], axis=1) / dt_s
        speed[at_end] = np.minimum(mean, remaining)
    return direction_bin(track.xy_m[ahead] - xy), speed


class RolloutRecorder:
    """Wraps a policy and keeps, for every active episode and step, where the robot was and
    the scan it saw (for :func:`rollout_samples`)."""

    def __init__(self, policy):
        self.policy = policy
        self.name = policy.name
        self.steps: list[tuple[np.ndarray, np.ndarray, np.ndarray, int]] = []

    def reset(self, n_episodes: int) -> None:
        self.policy.reset(n_episodes)
        self.steps = []

    def act(self, observation):
        self.steps.append(
            (
                observation.active.copy(),
                observation.robot_xy_m.copy(),
                observation.state[:, 1, :N_BINS].copy(),
                int(observation.step),
            )
        )
        return self.policy.act(observation)


def rollout_samples(
    scene: Scene,
    person_ids: list[int],
    recorder: RolloutRecorder,
    config: LabelConfig,
    *,
    max_steps_per_episode: int,
    rng: np.random.Generator,
) -> PlusSamples:
    """Samples of the states a recorded closed-loop run reached (episode ``i`` replaced
    ``person_ids[i]``), at most ``max_steps_per_episode`` per episode (a seeded pick)."""
    active = np.stack([s[0] for s in recorder.steps])  # (T, N)
    xy = np.stack([s[1] for s in recorder.steps])  # (T, N, 2)
    scans = np.stack([s[2] for s in recorder.steps])  # (T, N, 360)
    people_velocities = forward_velocities(scene)
    parts = []
    for i, pid in enumerate(person_ids):
        track = scene.track(int(pid))
        steps = np.nonzero(active[:, i])[0]
        if len(steps) > max_steps_per_episode:
            steps = np.sort(rng.choice(steps, max_steps_per_episode, replace=False))
        if len(steps) == 0:
            continue
        hist = np.maximum(steps[:, None] - np.arange(config.history)[None, :], 0)
        here = xy[steps, i]
        frames = track.frames[0] + steps * scene.frame_step
        direction, speed = recovery_labels(track, here, config, scene.dt_s, scene.frame_step)
        goal = np.repeat(track.goal_xy_m[None], len(steps), axis=0)
        owner = np.full(len(steps), int(pid))
        parts.append(
            _finish(
                scene,
                here,
                frames,
                owner,
                goal,
                scans[hist, i],
                moves_from(xy[hist, i]),
                direction,
                speed,
                KIND_ROLLOUT,
                config,
                people_velocities,
            )
        )
    return concatenate(parts)


def future_scans(scene: Scene, samples: PlusSamples, steps: int, config: LabelConfig) -> np.ndarray:
    """Scans (S', steps, 360) float32 in each state's goal frame, ray-cast from the state's
    position at its next ``steps`` frames (the people moved, the robot did not), for the
    states of ``scene`` (``samples.scene == scene.name``, in order)."""
    rows = np.nonzero(samples.scene == scene.name)[0]
    xy, frames, owner = samples.xy_m[rows], samples.frame[rows], samples.person_id[rows]
    world = np.stack(
        [
            _scan(scene, xy, frames + k * scene.frame_step, owner, config)
            for k in range(1, steps + 1)
        ],
        axis=1,
    )
    return goal_frame(world, samples.goal_bin[rows])


def perceived(
    probability: np.ndarray, truth: np.ndarray, threshold: float = 0.5
) -> dict[str, float]:
    """Recall and precision of person beams: ``probability`` and ``truth`` (S, nb)."""
    said = np.asarray(probability) > threshold
    truth = np.asarray(truth, dtype=bool)
    recall = float(said[truth].mean()) if truth.any() else float("nan")
    precision = float(truth[said].mean()) if said.any() else float("nan")
    return {"recall": recall, "precision": precision}
