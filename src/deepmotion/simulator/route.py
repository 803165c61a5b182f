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

from deepmotion.data.obstacles import ObstacleMap
from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.simulator.grid_paths import FreeGrid, cell_index, grow_walls
from deepmotion.simulator.walls import wall_stop

# The most cells of a route grid (the ETH maps make 8,000 and 26,000 at 0.2 m), and of the
# shortest paths from every cell to every episode's goal (12 bytes each): both bounded before
# anything of their size is allocated.
MAX_ROUTE_CELLS = 1_000_000
MAX_ROUTE_PATH_CELLS = 50_000_000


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
        self.shape = tuple(int(v) for v in np.ceil((hi - lo) / c.cell_m))  # (nx, ny)
        _check_size(scene, self.shape, hi - lo, len(goals), c.cell_m)
        free = ~grow_walls(self._wall_cells(), c.clearance_m, c.cell_m)
        goal_cells = self.cell_of(goals)
        # a goal cell is always free (people end next to walls; the route ends at the goal)
        free[goal_cells[:, 0], goal_cells[:, 1]] = True
        self.grid = FreeGrid(free, lo, c.cell_m)
        # (goals, free cells): path length to each goal, and the next cell towards it (-9999)
        self.length_m, self.next_cell = self.grid.paths_to(goal_cells)

    # ------------------------------------------------------------------ grid
    def cell_of(self, xy_m: np.ndarray) -> np.ndarray:
        """Grid cells (..., 2) ``(ix, iy)`` of world points, clipped to the grid."""
        return cell_index(xy_m, self.origin_m, self.config.cell_m, self.shape)

    def _wall_cells(self) -> np.ndarray:
        """(nx, ny) True where an obstacle pixel (its centre or a corner) falls in the cell."""
        occ = self.obstacle_map.occupied
        walls = np.zeros(self.shape, dtype=bool)
        rc = np.argwhere(occ).astype(np.float64)
        for offset in ([0.0, 0.0], [-0.5, -0.5], [-0.5, 0.5], [0.5, -0.5], [0.5, 0.5]):
            cells = self.cell_of(self.obstacle_map.pixel_to_world(rc + offset))
            walls[cells[:, 0], cells[:, 1]] = True
        return walls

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
        c = self.config
        for i in blocked:
            row = int(rows[i])
            goals[i] = self.grid.route_goal(
                xy[i],
                goals[i],
                self.length_m[row],
                self.next_cell[row],
                self.in_sight,
                lookahead_m=c.lookahead_m,
                snap_m=c.snap_m,
            )
        return goals


def _check_size(
    scene: Scene, shape: tuple[int, int], size_m: np.ndarray, n_goals: int, cell_m: float
) -> None:
    """A one-line error, naming the map and H.txt, for a route grid past
    :data:`MAX_ROUTE_CELLS` or shortest paths past :data:`MAX_ROUTE_PATH_CELLS`."""
    cells = shape[0] * shape[1]
    source = scene.obstacle_map.source or scene.name
    h_file = scene.folder / "H.txt"
    if cells > MAX_ROUTE_CELLS:
        raise DeepMotionError(
            f"with the scale of {h_file} the map (and the tracks) span {size_m[0]:,.0f} x "
            f"{size_m[1]:,.0f} m, a route grid of {shape[0]:,} x {shape[1]:,} = {cells:,} cells "
            f"of {cell_m:g} m; expected at most {MAX_ROUTE_CELLS:,} (MAX_ROUTE_CELLS): check that "
            "H.txt maps pixels to metres, or run without --route",
            file=source,
        )
    if cells * n_goals > MAX_ROUTE_PATH_CELLS:
        raise DeepMotionError(
            f"routes to {n_goals:,} goals over a grid of {cells:,} cells are "
            f"{cells * n_goals:,} path cells; expected at most {MAX_ROUTE_PATH_CELLS:,} "
            "(MAX_ROUTE_PATH_CELLS): evaluate fewer people at once, or run without --route",
            file=source,
        )
