"""The detour: go round a wall the robot's own scan shows, the shortest way the scan allows.

``deepmotion_plus``'s network learnt from people how to walk among people, but a 6 m view
does not tell it which way round a long wall to go: where a wall stands across the straight
line to the goal it slides along the wall towards the goal's side and can end pressed against
it. The detour is the small geometric planner a robot's navigation stack runs on its own
sensor data (a local costmap, no map given): it reads only the state (the newest scan, in
world-frame beams, and the target) and changes only the goal the network is shown.

Per robot and step:

1. **Walls in the scan.** Consecutive returns are one surface when they are closer than a
   surface seen at ``incidence_deg`` would leave them (the adaptive breakpoint distance
   ``max(link_m, r sin(beam) / sin(incidence - beam))``, ``r`` the nearer range), or when the
   segment between them continues the line of the segment before or after it (the third
   return within ``collinear_m`` of that line, at most ``collinear_gap_m`` on: a wall seen at
   a grazing angle, whose returns lie metres apart). A surface at least
   ``min_wall_m`` long is a wall; people (a disc of 0.4 m, a group of a few) are shorter and
   are left to the network.
2. **Blocked?** The straight line from the robot to its goal (from ``clearance_m + cell_m``
   on, where the robot may itself touch a wall) comes within ``clearance_m`` of a wall
   segment. If not, the network sees its goal, unchanged.
3. **Route.** On a grid of ``cell_m`` cells over the robot, its goal and the walls within
   ``padding_m`` of them, the walls (returns and the segments between linked returns) grown
   by ``clearance_m``; what the scan does not show counts as free. The shortest path to the
   goal and the goal shown along it are those of routing on a map
   (:class:`deepmotion.simulator.grid_paths.FreeGrid`: the farthest cell of the path's next
   ``lookahead_m`` metres in straight sight, at the path's length).

It has no parameters to train and the trainer never uses it: a checkpoint is the same with or
without it (``deepmotion_plus@nodetour`` is the network alone). :class:`DetourPolicy` wraps
any policy that reads the state; :func:`detour_state` is the same on a batch of states, for a
robot running the exported ONNX network (numpy and scipy only).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

from deepmotion.errors import DeepMotionError
from deepmotion.models.names import DETOUR_METHODS
from deepmotion.simulator.encoding import N_BINS, encode_target
from deepmotion.simulator.grid_paths import FreeGrid, cell_index, grow_walls
from deepmotion.simulator.lidar import beam_directions
from deepmotion.simulator.policy import Action, Observation, Policy


@dataclass(frozen=True)
class DetourConfig:
    """Lengths in metres, angles in degrees (module docstring)."""

    link_m: float = 0.3
    incidence_deg: float = 10.0
    collinear_m: float = 0.15
    collinear_gap_m: float = 6.0
    min_wall_m: float = 3.0
    cell_m: float = 0.2
    clearance_m: float = 0.3
    padding_m: float = 8.0
    lookahead_m: float = 6.0
    snap_m: float = 1.0

    def __post_init__(self) -> None:
        positive = (self.link_m, self.cell_m, self.lookahead_m, self.min_wall_m)
        others = (self.collinear_m, self.collinear_gap_m, self.clearance_m, self.padding_m)
        beam_deg = 360.0 / N_BINS
        if (
            not all(np.isfinite(v) and v > 0 for v in positive)
            or not all(np.isfinite(v) and v >= 0 for v in (*others, self.snap_m))
            or not beam_deg < self.incidence_deg <= 90.0
        ):
            raise DeepMotionError(
                "DetourConfig needs link_m, cell_m, lookahead_m and min_wall_m > 0, the other "
                f"lengths >= 0 (finite) and {beam_deg:g} < incidence_deg <= 90: {self}"
            )


@dataclass(frozen=True)
class ScanWalls:
    """The walls of a batch of scans, robot-relative: returns ``points_m`` (N, B, 2) and
    ``segment`` (N, B) bool, True where the segment from return ``b`` to return ``b + 1``
    (circular) is part of a wall."""

    points_m: np.ndarray
    segment: np.ndarray

    def segment_ends(self, row: int) -> tuple[np.ndarray, np.ndarray]:
        """The wall segments of one scan: start and end points (S, 2) each."""
        b = np.nonzero(self.segment[row])[0]
        return self.points_m[row, b], self.points_m[row, (b + 1) % self.segment.shape[1]]


@functools.lru_cache(maxsize=4)
def _directions(n_beams: int) -> np.ndarray:
    """The beams' unit vectors (n_beams, 2), read-only (made once per beam count)."""
    d = beam_directions(n_beams)
    d.flags.writeable = False
    return d


def _cross(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    return u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0]


def _on_line(u: np.ndarray, w: np.ndarray, tolerance_m: float) -> np.ndarray:
    """Whether ``w`` continues ``u`` (both (..., 2)): forwards, within ``tolerance_m`` of its line."""
    norm = np.linalg.norm(u, axis=-1)
    unit = u / np.maximum(norm, 1e-9)[..., None]
    ahead = np.sum(unit * w, axis=-1) > 0
    return (norm > 1e-6) & ahead & (np.abs(_cross(unit, w)) < tolerance_m)


def scan_walls(ranges_m: np.ndarray, range_m: float, config: DetourConfig) -> ScanWalls:
    """The walls (module docstring, step 1) of scans ``ranges_m`` (N, B): world-frame beams
    (beam ``b`` at ``b * 360 / B`` degrees), ``range_m`` the LiDAR's range (no return)."""
    ranges = np.asarray(ranges_m, dtype=np.float64)
    n, b = ranges.shape
    points = ranges[..., None] * _directions(b)[None]
    hit = ranges < range_m * (1.0 - 1e-6)
    nxt = (np.arange(b) + 1) % b
    prv = (np.arange(b) - 1) % b
    step = points[:, nxt] - points  # (N, B, 2): from return b to return b + 1
    gap = np.linalg.norm(step, axis=-1)
    beam = np.deg2rad(360.0 / b)
    limit = np.maximum(
        config.link_m,
        np.minimum(ranges, ranges[:, nxt])
        * np.sin(beam)
        / np.sin(np.deg2rad(config.incidence_deg) - beam),
    )
    both = hit & hit[:, nxt]
    link = both & (gap < limit)
    # a wall seen at a grazing angle: the segment continues the line of the one before it
    # (forwards) or of the one after it (backwards), both between returns
    along = both & (gap <= config.collinear_gap_m)
    forwards = along & both[:, prv] & _on_line(step[:, prv], step, config.collinear_m)
    backwards = along & both[:, nxt] & _on_line(-step[:, nxt], -step, config.collinear_m)
    link |= forwards | backwards
    # the chains: maximal runs of linked segments around the circle, and their lengths
    start = (np.argmax(~link, axis=1) + 1) % b  # just after a break (any place if none)
    order = (start[:, None] + np.arange(b)[None]) % b
    linked = np.take_along_axis(link, order, axis=1)
    chain = np.cumsum(~linked, axis=1)  # a run's segments share the id of the break before it
    rows = np.repeat(np.arange(n), b)
    flat = rows * (b + 1) + chain.ravel()
    length = np.bincount(
        flat, weights=np.take_along_axis(gap * link, order, axis=1).ravel(), minlength=n * (b + 1)
    )
    wall = linked & (length[flat].reshape(n, b) >= config.min_wall_m)
    segment = np.zeros_like(link)
    np.put_along_axis(segment, order, wall, axis=1)
    return ScanWalls(points_m=points, segment=segment)


def _line_start(goal_distance_m: np.ndarray, config: DetourConfig) -> np.ndarray:
    """How far along the straight line to each goal, ``goal_distance_m`` (N,) away, the test of
    step 2 begins (N,): the robot's own neighbourhood, where it may touch a wall, is left out."""
    return np.minimum(config.clearance_m + config.cell_m, goal_distance_m)


@functools.lru_cache(maxsize=4)
def _next_beam(n_beams: int) -> np.ndarray:
    """The index of each beam's next one, ``(b + 1) % n_beams``, read-only."""
    nxt = (np.arange(n_beams) + 1) % n_beams
    nxt.flags.writeable = False
    return nxt


# How far (m) past ``clearance_m`` across the line a segment is still tested exactly: more than
# the rounding of the test's own arithmetic, so no segment it would find close is left out.
SLACK_M = 1e-6


def close_segments(points_m: np.ndarray, goals_m: np.ndarray, config: DetourConfig) -> np.ndarray:
    """(N, B) whether the segment from return ``b`` to return ``b + 1`` of ``points_m``
    (N, B, 2, robot-relative) comes within ``clearance_m`` of the straight line to the goal
    ``goals_m`` (N, 2), from :func:`_line_start` on. Computed in each goal's frame (the line
    on the x axis from ``s`` to ``d``), in few operations: it runs for every robot and step.
    Only the segments reaching within ``clearance_m`` (+ :data:`SLACK_M`) of the x axis can be
    close, and the exact test (:func:`_close_to_line`) runs on those alone."""
    goals = np.asarray(goals_m, dtype=np.float64)
    d = np.linalg.norm(goals, axis=1)
    s = _line_start(d, config)
    d = d[:, None]
    unit = np.where(d > 1e-9, goals / np.maximum(d, 1e-9), [1.0, 0.0])  # at the goal: any
    c, n = unit.T[..., None]  # the goal direction's cos and sin
    x = points_m[..., 0] * c + points_m[..., 1] * n
    y = points_m[..., 1] * c - points_m[..., 0] * n
    nxt = _next_beam(x.shape[1])
    y2 = y[:, nxt]
    reach = config.clearance_m + SLACK_M
    rows, b = np.nonzero((np.minimum(y, y2) < reach) & (np.maximum(y, y2) > -reach))
    close = np.zeros(x.shape, dtype=bool)
    if len(rows):
        ends = (x[rows, b], y[rows, b], x[rows, nxt[b]], y2[rows, b])
        close[rows, b] = _close_to_line(*ends, s[rows], d[rows, 0], config.clearance_m)
    return close


def _close_to_line(
    x: np.ndarray,
    y: np.ndarray,
    x2: np.ndarray,
    y2: np.ndarray,
    s: np.ndarray,
    d: np.ndarray,
    clearance_m: float,
) -> np.ndarray:
    """Whether each segment from ``(x, y)`` to ``(x2, y2)`` (goal frame, all (K,)) crosses the
    line on the x axis from ``s`` to ``d`` (K,) or comes within ``clearance_m`` of it."""
    gap = np.minimum(np.hypot(x - np.clip(x, s, d), y), np.hypot(x2 - np.clip(x2, s, d), y2))
    ex, ey = x2 - x, y2 - y
    length2 = np.maximum(ex * ex + ey * ey, 1e-12)
    for end in (s, d):  # each end of the line to each segment
        t = np.clip(((end - x) * ex - y * ey) / length2, 0.0, 1.0)
        gap = np.minimum(gap, np.hypot(x + t * ex - end, y + t * ey))
    with np.errstate(divide="ignore", invalid="ignore"):
        across = x - ex * y / ey  # where the segment crosses the x axis
    crossing = (y * y2 < 0) & (across > s) & (across < d)
    return crossing | (gap < clearance_m)


def blocked_by_walls(walls: ScanWalls, goals_m: np.ndarray, config: DetourConfig) -> np.ndarray:
    """(N,) whether each robot's straight line to its goal ``goals_m`` (N, 2, robot-relative)
    comes within ``clearance_m`` of a wall (module docstring, step 2)."""
    return _blocked(walls, close_segments(walls.points_m, goals_m, config))


def _blocked(walls: ScanWalls, close: np.ndarray) -> np.ndarray:
    """(N,) whether a wall segment of ``walls`` is among the ``close`` (N, B) segments."""
    return np.any(walls.segment & close, axis=1)


def detour_goal(walls: ScanWalls, row: int, goal_m: np.ndarray, config: DetourConfig) -> np.ndarray:
    """The goal (2,) shown to robot ``row`` of ``walls`` whose goal is ``goal_m`` (robot-relative)
    and whose straight line is blocked (module docstring, step 3)."""
    a, b = walls.segment_ends(row)
    robot = np.zeros(2)
    near = np.concatenate([robot[None], goal_m[None]])
    lo_box = near.min(axis=0) - config.padding_m
    hi_box = near.max(axis=0) + config.padding_m
    # the wall segments drawn as points every half cell
    counts = np.ceil(np.linalg.norm(b - a, axis=1) / (config.cell_m / 2)).astype(int) + 1
    t = np.concatenate([np.linspace(0.0, 1.0, c + 1) for c in counts])
    which = np.repeat(np.arange(len(a)), counts + 1)
    points = a[which] + t[:, None] * (b[which] - a[which])
    points = points[np.all((points >= lo_box) & (points <= hi_box), axis=1)]
    lo = lo_box
    shape = tuple(int(v) for v in np.ceil((hi_box - lo_box) / config.cell_m).astype(int))
    wall_cells = np.zeros(shape, dtype=bool)
    cells = cell_index(points, lo, config.cell_m, shape)
    wall_cells[cells[:, 0], cells[:, 1]] = True
    free = ~grow_walls(wall_cells, config.clearance_m, config.cell_m)
    goal_cell = cell_index(goal_m, lo, config.cell_m, shape)
    free[goal_cell[0], goal_cell[1]] = True
    grid = FreeGrid(free, lo, config.cell_m)
    lengths, next_cell = grid.paths_to(goal_cell[None])

    def in_sight(from_m: np.ndarray, to_m: np.ndarray) -> np.ndarray:
        """A straight move on free cells (sampled every half cell)."""
        offset = to_m - from_m
        n = (
            int(np.ceil(np.max(np.linalg.norm(offset, axis=1), initial=0.0) / (config.cell_m / 2)))
            + 2
        )
        s = np.linspace(0.0, 1.0, n)
        samples = from_m[:, None] + s[None, :, None] * offset[:, None]
        c = grid.cell_of(samples)
        clear = free[c[..., 0], c[..., 1]]
        # the robot's own neighbourhood may touch a wall (as in step 2)
        clear |= (s * np.linalg.norm(offset, axis=1)[:, None]) < config.clearance_m + config.cell_m
        return clear.all(axis=1)

    return grid.route_goal(
        robot,
        goal_m,
        lengths[0],
        next_cell[0],
        in_sight,
        lookahead_m=config.lookahead_m,
        snap_m=config.snap_m,
    )


def _goals_from_state(state: np.ndarray) -> np.ndarray:
    """Robot-relative goals (N, 2) from the states' targets (direction bin centre, distance)."""
    target = state[:, 1, N_BINS:]
    bins = np.argmax(target[:, :N_BINS], axis=1)
    angle = np.deg2rad((bins + 0.5) * 360.0 / N_BINS)
    distance = target[:, N_BINS].astype(np.float64)
    return distance[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)


def detour_state(
    state: np.ndarray,
    range_m: float,
    config: DetourConfig | None = None,
    rows: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """States (N, 2, 721) with the detour's goal in the target of every robot whose straight
    line a wall in its newest scan blocks (of ``rows``, default all), and which those were
    (N,) bool. ``range_m``: the LiDAR's range (a beam that far saw nothing)."""
    config = config or DetourConfig()
    state = np.asarray(state, dtype=np.float32)
    if state.ndim != 3 or state.shape[1:] != (2, 2 * N_BINS + 1):
        raise DeepMotionError(
            f"detour_state needs states of shape (N, 2, {2 * N_BINS + 1}), got {state.shape}"
        )
    rows = np.arange(len(state)) if rows is None else np.asarray(rows, dtype=np.int64)
    used = np.zeros(len(state), dtype=bool)
    if len(rows) == 0:
        return state, used
    # step 2 first, on every segment between two returns (cheap); the walls (step 1) only for
    # the robots with such a segment near their line
    goals = _goals_from_state(state[rows])
    ranges = state[rows, 1, :N_BINS].astype(np.float64)
    hit = ranges < range_m * (1.0 - 1e-6)
    points = ranges[..., None] * _directions(N_BINS)[None]
    after = hit[:, _next_beam(N_BINS)]  # the next beam's (np.roll costs more)
    close = close_segments(points, goals, config) & hit & after
    near = np.nonzero(close.any(axis=1))[0]
    if len(near) == 0:
        return state, used
    rows, goals, close = rows[near], goals[near], close[near]
    walls = scan_walls(ranges[near], range_m, config)
    blocked = np.nonzero(_blocked(walls, close))[0]
    if len(blocked) == 0:
        return state, used
    out = state.copy()
    for k in blocked:
        shown = detour_goal(walls, int(k), goals[k], config)
        out[rows[k], :, N_BINS:] = encode_target(np.zeros(2), shown)
        used[rows[k]] = True
    return out, used


def with_detour(policy: Policy, method: str, detour: bool = True) -> Policy:
    """``policy`` in a :class:`DetourPolicy` if ``method`` detours (:data:`DETOUR_METHODS`)
    and ``detour`` is True; else ``policy`` itself."""
    return DetourPolicy(policy) if detour and method in DETOUR_METHODS else policy


class DetourPolicy:
    """``policy`` driven with the detour's goals in its states (module docstring). Counts the
    robot-steps it changed (``detoured_steps``)."""

    def __init__(self, policy: Policy, config: DetourConfig | None = None):
        self.policy = policy
        self.name = policy.name
        self.config = config or DetourConfig()
        self.detoured_steps = 0

    def reset(self, n_episodes: int) -> None:
        self.policy.reset(n_episodes)

    def act(self, observation: Observation) -> Action:
        rows = np.nonzero(np.asarray(observation.active, dtype=bool))[0]
        state, used = detour_state(observation.state, observation.lidar_range_m, self.config, rows)
        self.detoured_steps += int(used.sum())
        if used.any():
            observation = dataclasses.replace(observation, state=state)
        return self.policy.act(observation)
