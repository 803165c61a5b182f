"""Shortest paths on a grid of free cells, and the goal a robot is shown to follow one.

Two users: routing on the static map (:mod:`deepmotion.simulator.route`: the grid of the
scene's map) and the detour of a learned planner (:mod:`deepmotion.models.detour`: the grid of
the walls in the robot's own scan). Both grow their walls by a clearance
(:func:`grow_walls`), find the shortest 8-connected paths to a goal on the free cells
(:class:`FreeGrid`) and show the robot a goal along the path (:meth:`FreeGrid.route_goal`):
the farthest cell of the path's next ``lookahead_m`` metres in straight sight of the robot is
the waypoint, and the goal shown lies along the waypoint's direction at the path's length
(distance to the waypoint plus the waypoint cell's path length), so a policy slowing down near
its goal slows down at the end of the path, not at every corner.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

_NEIGHBOURS = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if (dx, dy) != (0, 0)]

# in_sight(from_xy_m (N, 2), to_xy_m (N, 2)) -> (N,) bool: whether each straight move is free
SightTest = Callable[[np.ndarray, np.ndarray], np.ndarray]


def grow_walls(walls: np.ndarray, clearance_m: float, cell_m: float) -> np.ndarray:
    """``walls`` (nx, ny) bool grown by a disc of ``clearance_m`` (cells within it of a wall)."""
    radius = int(np.ceil(clearance_m / cell_m - 1e-9))
    if radius == 0:
        return walls.copy()
    r = np.arange(-radius, radius + 1)
    disc = (r[:, None] ** 2 + r[None, :] ** 2) <= radius**2
    return ndimage.binary_dilation(walls, structure=disc)


def cell_index(
    xy_m: np.ndarray, origin_m: np.ndarray, cell_m: float, shape: tuple[int, ...]
) -> np.ndarray:
    """Grid cells (..., 2) ``(ix, iy)`` of world points, clipped to a grid of ``shape``."""
    cells = np.floor((np.asarray(xy_m, dtype=np.float64) - origin_m) / cell_m)
    return np.clip(cells.astype(np.int64), 0, np.array(shape) - 1)


class FreeGrid:
    """The free cells (``free``: (nx, ny) bool, cell ``(ix, iy)`` covering
    ``origin_m + [ix, iy] * cell_m`` onwards) and their 8-connected graph (no diagonal step
    between two wall cells), edges weighted by their length in metres."""

    def __init__(self, free: np.ndarray, origin_m: np.ndarray, cell_m: float):
        self.free = np.asarray(free, dtype=bool)
        self.shape = tuple(int(v) for v in self.free.shape)
        self.origin_m = np.asarray(origin_m, dtype=np.float64)
        self.cell_m = float(cell_m)
        self.cells = np.argwhere(self.free)  # (free cells, 2): each free cell's (ix, iy)
        self.index = np.full(self.shape, -1, dtype=np.int64)  # a cell's row in cells, or -1
        self.index[self.cells[:, 0], self.cells[:, 1]] = np.arange(len(self.cells))
        self.graph = self._graph()

    def cell_of(self, xy_m: np.ndarray) -> np.ndarray:
        """Grid cells (..., 2) ``(ix, iy)`` of world points, clipped to the grid."""
        return cell_index(xy_m, self.origin_m, self.cell_m, self.shape)

    def centre_of(self, cells: np.ndarray) -> np.ndarray:
        return self.origin_m + (np.asarray(cells, dtype=np.float64) + 0.5) * self.cell_m

    def _graph(self) -> csr_matrix:
        nx, ny = self.shape
        free_cells = self.cells
        rows, cols, weights = [], [], []
        for dx, dy in _NEIGHBOURS:
            to = free_cells + (dx, dy)
            inside = (to[:, 0] >= 0) & (to[:, 0] < nx) & (to[:, 1] >= 0) & (to[:, 1] < ny)
            source = np.nonzero(inside)[0]
            target = self.index[to[inside, 0], to[inside, 1]]
            keep = target >= 0
            if dx and dy:  # no diagonal step between two wall cells
                side_a = self.free[free_cells[source, 0] + dx, free_cells[source, 1]]
                side_b = self.free[free_cells[source, 0], free_cells[source, 1] + dy]
                keep &= side_a & side_b
            rows.append(source[keep])
            cols.append(target[keep])
            weights.append(np.full(int(keep.sum()), np.hypot(dx, dy) * self.cell_m))
        n = len(free_cells)
        return coo_matrix(
            (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
        ).tocsr()

    def paths_to(self, goal_cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For free ``goal_cells`` (G, 2): the path length (G, free cells) in metres from every
        free cell to each goal (inf: none), and each cell's next cell on it (negative: none)."""
        index = self.index[goal_cells[:, 0], goal_cells[:, 1]]
        lengths, previous = dijkstra(self.graph, indices=index, return_predecessors=True)
        return np.atleast_2d(lengths), np.atleast_2d(previous)

    def start_cell(self, xy_m: np.ndarray, lengths_m: np.ndarray, snap_m: float) -> int:
        """The free cell a path from ``xy_m`` starts at: its own, else the nearest cell within
        ``snap_m`` that reaches the goal of ``lengths_m`` (free cells,); -1: none."""
        cell = self.cell_of(xy_m)
        here = self.index[cell[0], cell[1]]
        if here >= 0 and np.isfinite(lengths_m[here]):
            return int(here)
        reach = int(np.ceil(snap_m / self.cell_m))
        lo = np.maximum(cell - reach, 0)
        hi = np.minimum(cell + reach + 1, np.array(self.shape))
        block = self.index[lo[0] : hi[0], lo[1] : hi[1]]
        candidates = block[block >= 0]
        candidates = candidates[np.isfinite(lengths_m[candidates])]
        if len(candidates) == 0:
            return -1
        distance = np.linalg.norm(self.centre_of(self.cells[candidates]) - xy_m, axis=1)
        close = distance <= snap_m
        if not close.any():
            return -1
        return int(candidates[close][np.argmin(distance[close])])

    def route_goal(
        self,
        xy_m: np.ndarray,
        goal_xy_m: np.ndarray,
        lengths_m: np.ndarray,
        next_cell: np.ndarray,
        in_sight: SightTest,
        *,
        lookahead_m: float,
        snap_m: float,
    ) -> np.ndarray:
        """The goal (2,) shown to a robot at ``xy_m`` following the paths (``lengths_m``,
        ``next_cell``: one row of :meth:`paths_to`) to ``goal_xy_m`` (module docstring); the
        goal itself when no path starts within ``snap_m`` of the robot."""
        start = self.start_cell(xy_m, lengths_m, snap_m)
        if start < 0:
            return goal_xy_m
        path = [start]
        steps = int(np.ceil(lookahead_m / self.cell_m))
        while len(path) <= steps:
            nxt = next_cell[path[-1]]
            if nxt < 0:  # the goal's cell
                break
            path.append(int(nxt))
        centres = self.centre_of(self.cells[path])
        seen = in_sight(np.repeat(xy_m[None], len(path), axis=0), centres)
        # the farthest cell in sight (the first cell is next to the robot: in sight but for
        # a wall inside the robot's own cell, then it is the waypoint anyway)
        far = int(np.nonzero(seen)[0].max()) if seen.any() else 0
        if next_cell[path[far]] < 0:
            waypoint = goal_xy_m  # the path's end is in sight
            remaining_m = 0.0
        else:
            waypoint = centres[far]
            remaining_m = float(lengths_m[path[far]])
        offset = waypoint - xy_m
        distance = float(np.linalg.norm(offset))
        if distance < 1e-9:
            return goal_xy_m
        return xy_m + offset / distance * (distance + remaining_m)
