"""Routing on the static map: the goal a robot steers to when it knows the map.

With ``SimConfig(route=True)`` the robot has the scene's static map and a global planner, as a
robot with a map and a navigation stack would: whenever a wall lies on the straight line to
its goal, the goal it is shown (the state's target and ``Observation.goal_xy_m``) is the
*route goal*, a point in the direction of the map's shortest path at that path's length. Every
method then steers along the route without knowing it is routed; where the goal is in sight
(the simulator's wall stop would let the robot walk straight to it) the route goal is the goal
itself, so open scenes and scenes without a map are unchanged.

The route (:class:`RouteMap`):

- a grid of ``cell_m`` cells over the map's footprint and the people's positions (padded); a
  cell is a wall if any obstacle pixel falls in it, then walls are grown by ``clearance_m``
  (the route keeps that far from them);
- for each episode's goal, the shortest 8-connected path length from every free cell to the
  goal's cell (Dijkstra), and each cell's next cell on that path;
- at a step, from the robot's cell (or the nearest free cell within ``snap_m``), the path's
  next ``lookahead_m`` metres; the farthest of its cells in sight of the robot (the simulator's
  wall stop would not stop a straight move there) is the waypoint. The route goal
  lies along the waypoint's direction at the route's length (distance to the waypoint plus the
  waypoint cell's path length), so a policy slowing down near its goal slows down at the end
  of the route, not at every corner.

A robot no free cell of which reaches the goal (a goal inside a grown wall, a closed room) is
shown its goal, as without routing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from deepmotion.data.obstacles import ObstacleMap
from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.simulator.walls import wall_stop

_NEIGHBOURS = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if (dx, dy) != (0, 0)]


@dataclass(frozen=True)
class RouteConfig:
    """Lengths in metres (module docstring)."""

    cell_m: float = 0.2
    clearance_m: float = 0.2
    lookahead_m: float = 6.0
    snap_m: float = 1.0
    padding_m: float = 2.0

    def __post_init__(self) -> None:
        lengths = (self.cell_m, self.lookahead_m)
        others = (self.clearance_m, self.snap_m, self.padding_m)
        if not all(np.isfinite(v) and v > 0 for v in lengths) or not all(
            np.isfinite(v) and v >= 0 for v in others
        ):
            raise DeepMotionError(
                "RouteConfig needs cell_m and lookahead_m > 0 and clearance_m, "
                f"snap_m and padding_m >= 0 (finite): {self}"
            )


class RouteMap:
    """The route grid of one scene and the shortest paths to a batch of goals."""

    def __init__(self, scene: Scene, goals_xy_m: np.ndarray, config: RouteConfig | None = None):
        self.config = config or RouteConfig()
        self.obstacle_map: ObstacleMap = scene.obstacle_map
        goals = np.asarray(goals_xy_m, dtype=np.float64).reshape(-1, 2)
        self.goals_xy_m = goals
        self.enabled = scene.has_map
        if not self.enabled:
            return
        c = self.config
        tracks = np.concatenate([t.xy_m for t in scene.tracks.values()])
        lo_map, hi_map = scene.obstacle_map.world_bounds_m()
        lo = np.minimum(lo_map, tracks.min(axis=0)) - c.padding_m
        hi = np.maximum(hi_map, tracks.max(axis=0)) + c.padding_m
        self.origin_m = lo
        self.shape = tuple(int(v) for v in np.ceil((hi - lo) / c.cell_m).astype(int))  # (nx, ny)
        self.free = ~self._grow(self._wall_cells())
        goal_cells = self.cell_of(goals)
        # a goal cell is always free (people end next to walls; the route ends at the goal)
        self.free[goal_cells[:, 0], goal_cells[:, 1]] = True
        self._cells = np.argwhere(self.free)  # (free cells, 2): each free cell's (ix, iy)
        self._index = np.full(self.shape, -1, dtype=np.int64)  # a cell's row in _cells, or -1
        self._index[self._cells[:, 0], self._cells[:, 1]] = np.arange(len(self._cells))
        graph = self._graph()
        index = self._index[goal_cells[:, 0], goal_cells[:, 1]]
        lengths, previous = dijkstra(graph, indices=index, return_predecessors=True)
        self.length_m = lengths  # (goals, free cells): path length to each goal
        self.next_cell = previous  # (goals, free cells): the next cell towards the goal, -9999

    # ------------------------------------------------------------------ grid
    def cell_of(self, xy_m: np.ndarray) -> np.ndarray:
        """Grid cells (..., 2) ``(ix, iy)`` of world points, clipped to the grid."""
        cells = np.floor((np.asarray(xy_m, dtype=np.float64) - self.origin_m) / self.config.cell_m)
        return np.clip(cells.astype(np.int64), 0, np.array(self.shape) - 1)

    def centre_of(self, cells: np.ndarray) -> np.ndarray:
        return self.origin_m + (np.asarray(cells, dtype=np.float64) + 0.5) * self.config.cell_m

    def _wall_cells(self) -> np.ndarray:
        """(nx, ny) True where an obstacle pixel (its centre or a corner) falls in the cell."""
        occ = self.obstacle_map.occupied
        walls = np.zeros(self.shape, dtype=bool)
        rc = np.argwhere(occ).astype(np.float64)
        for offset in ([0.0, 0.0], [-0.5, -0.5], [-0.5, 0.5], [0.5, -0.5], [0.5, 0.5]):
            cells = self.cell_of(self.obstacle_map.pixel_to_world(rc + offset))
            walls[cells[:, 0], cells[:, 1]] = True
        return walls

    def _grow(self, walls: np.ndarray) -> np.ndarray:
        radius = int(np.ceil(self.config.clearance_m / self.config.cell_m - 1e-9))
        if radius == 0:
            return walls.copy()
        r = np.arange(-radius, radius + 1)
        disc = (r[:, None] ** 2 + r[None, :] ** 2) <= radius**2
        return ndimage.binary_dilation(walls, structure=disc)

    def _graph(self) -> csr_matrix:
        """The 8-connected free cells as a sparse graph, edges weighted by their length (m)."""
        nx, ny = self.shape
        free_cells = self._cells
        rows, cols, weights = [], [], []
        for dx, dy in _NEIGHBOURS:
            to = free_cells + (dx, dy)
            inside = (to[:, 0] >= 0) & (to[:, 0] < nx) & (to[:, 1] >= 0) & (to[:, 1] < ny)
            source = np.nonzero(inside)[0]
            target = self._index[to[inside, 0], to[inside, 1]]
            keep = target >= 0
            if dx and dy:  # no diagonal step between two wall cells
                side_a = self.free[free_cells[source, 0] + dx, free_cells[source, 1]]
                side_b = self.free[free_cells[source, 0], free_cells[source, 1] + dy]
                keep &= side_a & side_b
            rows.append(source[keep])
            cols.append(target[keep])
            weights.append(np.full(int(keep.sum()), np.hypot(dx, dy) * self.config.cell_m))
        n = len(free_cells)
        return coo_matrix(
            (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
        ).tocsr()

    # ------------------------------------------------------------------ sight
    def in_sight(self, from_xy_m: np.ndarray, to_xy_m: np.ndarray) -> np.ndarray:
        """(N,) whether the straight moves ``from -> to`` (N, 2) are free: the simulator's
        wall stop (:func:`deepmotion.simulator.walls.wall_stop`) would not stop them."""
        a = np.asarray(from_xy_m, dtype=np.float64).reshape(-1, 2)
        offset = np.asarray(to_xy_m, dtype=np.float64).reshape(-1, 2) - a
        length = np.linalg.norm(offset, axis=1)
        unit = offset / np.maximum(length, 1e-12)[:, None]
        _, blocked = wall_stop(self.obstacle_map, a, unit, length)
        return ~blocked

    # ------------------------------------------------------------------ the route goal
    def route_goals(self, xy_m: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """The route goals (N, 2) of robots at ``xy_m`` (N, 2) heading for the goals of
        ``rows`` (N,) (default: goal i for robot i). See the module docstring."""
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        rows = np.arange(len(xy)) if rows is None else np.asarray(rows, dtype=np.int64)
        goals = self.goals_xy_m[rows].copy()
        if not self.enabled or len(xy) == 0:
            return goals
        blocked = np.nonzero(~self.in_sight(xy, goals))[0]
        for i in blocked:
            goals[i] = self._route_goal(xy[i], int(rows[i]), goals[i])
        return goals

    def _start_cell(self, xy: np.ndarray, row: int) -> int:
        """The free cell a route from ``xy`` starts at: its own, else the nearest reachable
        cell within ``snap_m`` (-1: none)."""
        cell = self.cell_of(xy)
        here = self._index[cell[0], cell[1]]
        if here >= 0 and np.isfinite(self.length_m[row, here]):
            return int(here)
        reach = int(np.ceil(self.config.snap_m / self.config.cell_m))
        lo = np.maximum(cell - reach, 0)
        hi = np.minimum(cell + reach + 1, np.array(self.shape))
        block = self._index[lo[0] : hi[0], lo[1] : hi[1]]
        candidates = block[block >= 0]
        candidates = candidates[np.isfinite(self.length_m[row, candidates])]
        if len(candidates) == 0:
            return -1
        distance = np.linalg.norm(self.centre_of(self._cells[candidates]) - xy, axis=1)
        close = distance <= self.config.snap_m
        if not close.any():
            return -1
        return int(candidates[close][np.argmin(distance[close])])

    def _route_goal(self, xy: np.ndarray, row: int, goal: np.ndarray) -> np.ndarray:
        start = self._start_cell(xy, row)
        if start < 0:
            return goal
        path = [start]
        steps = int(np.ceil(self.config.lookahead_m / self.config.cell_m))
        while len(path) <= steps:
            nxt = self.next_cell[row, path[-1]]
            if nxt < 0:  # the goal's cell
                break
            path.append(int(nxt))
        centres = self.centre_of(self._cells[path])
        seen = self.in_sight(np.repeat(xy[None], len(path), axis=0), centres)
        # the farthest cell in sight (the first cell is next to the robot: in sight but for
        # a wall pixel inside the robot's own cell, then it is the waypoint anyway)
        far = int(np.nonzero(seen)[0].max()) if seen.any() else 0
        if path[far] == path[-1] and self.next_cell[row, path[-1]] < 0:
            waypoint = goal  # the route's end is in sight
            remaining_m = 0.0
        else:
            waypoint = centres[far]
            remaining_m = float(self.length_m[row, path[far]])
        offset = waypoint - xy
        distance = float(np.linalg.norm(offset))
        if distance < 1e-9:
            return goal
        return xy + offset / distance * (distance + remaining_m)
