"""The static obstacle map of a scene and its boundary seen as discs (for ray casting).

``ObstacleMap`` holds ``occupied[row, col]`` (non-zero pixels of ``map.png``) and the pixel ->
world homography. Its ``boundary_discs`` are the obstacle pixels on the boundary of an obstacle
(one with a free 8-neighbour, or on the image border), each a disc centred on the pixel's world
position whose radius reaches the pixel's farthest corner: a ray that enters an obstacle region
crosses one of its boundary pixels, so the first disc a ray meets lies within one pixel of the
true surface. Built once per map, on first use.

A scene without a map (no ``map.png``, or the four-column format) has the *empty* map,
:meth:`ObstacleMap.empty`: an image of 0 x 0 pixels, so nothing is ever occupied, there are no
boundary discs (the LiDAR sees people only, and nothing stops a move) and there is no
footprint (:meth:`ObstacleMap.world_bounds_m` refuses; ``Scene.world_bounds_m`` falls back to
the tracks).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from deepmotion.errors import DeepMotionError

# The most wall discs (boundary obstacle pixels) a map may have: every LiDAR scan and wall
# stop works through them (the ETH maps have 472 and 2,273).
MAX_WALL_DISCS = 100_000


def boundary_pixels(occupied: np.ndarray) -> np.ndarray:
    """(rows, cols) True where an obstacle pixel has a free 8-neighbour or lies on the image's
    border: the pixels that become wall discs."""
    padded = np.pad(occupied, 1, constant_values=False)
    rows, cols = occupied.shape
    interior = occupied.copy()
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            interior &= padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols]
    return occupied & ~interior


def check_wall_discs(count: int, source: str | None) -> None:
    """A one-line error (naming the map ``source``) when a map makes more than
    :data:`MAX_WALL_DISCS` wall discs."""
    if count > MAX_WALL_DISCS:
        raise DeepMotionError(
            f"the map has {count:,} boundary obstacle pixels, each a wall disc that every LiDAR "
            f"scan and every move is tested against; expected at most {MAX_WALL_DISCS:,} "
            "(MAX_WALL_DISCS): draw obstacles as solid regions, not noise or fine patterns",
            file=source,
        )


@dataclass(frozen=True, eq=False)
class Discs:
    """Static discs: centres (M, 2) metres and radii (M,) metres."""

    centres_m: np.ndarray
    radii_m: np.ndarray

    def __len__(self) -> int:
        return len(self.radii_m)

    @cached_property
    def tree(self) -> cKDTree:
        """A k-d tree over the centres, built on first use (short rays, nearest obstacle)."""
        return cKDTree(self.centres_m)

    def derived(self, key: Hashable, build: Callable[[Discs], object]) -> Any:
        """The structure ``build(self)`` made from these discs, built on first use for ``key``
        and kept with them (the fast LiDAR's per-map table: built once per map)."""
        cache = self.__dict__.setdefault("_derived", {})
        if key not in cache:
            cache[key] = build(self)
        return cache[key]


@dataclass(frozen=True, eq=False)
class ObstacleMap:
    """The static obstacle map: ``occupied[row, col]`` and the pixel -> world homography."""

    occupied: np.ndarray
    homography: np.ndarray
    source: str = ""

    @classmethod
    def empty(cls, source: str = "") -> ObstacleMap:
        """No map: 0 x 0 pixels and the identity homography (no obstacle anywhere)."""
        return cls(occupied=np.zeros((0, 0), dtype=bool), homography=np.eye(3), source=source)

    @property
    def is_empty(self) -> bool:
        """True for a scene without a map (:meth:`empty`); an all-free map is not empty."""
        return self.occupied.size == 0

    @property
    def shape_px(self) -> tuple[int, int]:
        return (int(self.occupied.shape[0]), int(self.occupied.shape[1]))

    def pixel_to_world(self, rc: np.ndarray) -> np.ndarray:
        """Map (..., 2) pixel coordinates ``(row, col)`` to world ``(x, y)`` metres."""
        rc = np.asarray(rc, dtype=np.float64)
        homog = np.concatenate([rc, np.ones(rc.shape[:-1] + (1,))], axis=-1) @ self.homography.T
        return homog[..., :2] / homog[..., 2:3]

    def world_to_pixel(self, xy_m: np.ndarray) -> np.ndarray:
        """Map (..., 2) world ``(x, y)`` metres to pixel coordinates ``(row, col)`` (float)."""
        xy_m = np.asarray(xy_m, dtype=np.float64)
        inverse = np.linalg.inv(self.homography)
        homog = np.concatenate([xy_m, np.ones(xy_m.shape[:-1] + (1,))], axis=-1) @ inverse.T
        return homog[..., :2] / homog[..., 2:3]

    def is_occupied(self, xy_m: np.ndarray) -> np.ndarray:
        """True where the world point falls on an obstacle pixel (outside the image: free)."""
        rc = np.rint(self.world_to_pixel(xy_m)).astype(np.int64)
        rows, cols = self.shape_px
        inside = (rc[..., 0] >= 0) & (rc[..., 0] < rows) & (rc[..., 1] >= 0) & (rc[..., 1] < cols)
        out = np.zeros(rc.shape[:-1], dtype=bool)
        out[inside] = self.occupied[rc[..., 0][inside], rc[..., 1][inside]]
        return out

    def world_bounds_m(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper world corners (m) of the axis-aligned box around the map's footprint."""
        if self.is_empty:
            raise DeepMotionError(
                "the scene has no obstacle map, so no map footprint; use Scene.world_bounds_m() "
                "(the box around the tracks)"
            )
        rows, cols = self.shape_px
        corners = np.array(
            [[-0.5, -0.5], [-0.5, cols - 0.5], [rows - 0.5, -0.5], [rows - 0.5, cols - 0.5]]
        )
        world = self.pixel_to_world(corners)
        return world.min(axis=0), world.max(axis=0)

    @cached_property
    def boundary_discs(self) -> Discs:
        """The boundary obstacle pixels as world discs circumscribing each pixel (at most
        :data:`MAX_WALL_DISCS`)."""
        boundary = boundary_pixels(self.occupied)
        check_wall_discs(int(boundary.sum()), self.source or None)
        rc = np.argwhere(boundary).astype(np.float64)
        centres = self.pixel_to_world(rc)
        corners = np.stack(
            [
                self.pixel_to_world(rc + offset)
                for offset in ([-0.5, -0.5], [-0.5, 0.5], [0.5, -0.5], [0.5, 0.5])
            ],
            axis=1,
        )  # (M, 4, 2)
        radii = np.linalg.norm(corners - centres[:, None, :], axis=-1).max(axis=1)
        return Discs(centres_m=centres, radii_m=radii)
