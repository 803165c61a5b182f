"""The wall stop: how far a move may go before the robot's centre touches a static obstacle."""

from __future__ import annotations

import numpy as np

from deepmotion.data.obstacles import ObstacleMap
from deepmotion.simulator.raycast import cast_rays


def wall_stop(
    obstacle_map: ObstacleMap,
    xy_m: np.ndarray,
    direction: np.ndarray,
    wanted_m: np.ndarray,
    *,
    margin_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Distances (N,) the moves from ``xy_m`` (N, 2) along unit ``direction`` (N, 2) may go,
    at most ``wanted_m`` (N,), and which moves were stopped short (N,) bool.

    A move is stopped where the robot's centre would come within ``margin_m`` of an obstacle
    pixel (the map's boundary discs). A move of zero length is never stopped, and a robot whose
    centre already lies on an obstacle pixel (possible only where the data starts a person
    there) moves freely until it is out. A scene without a map stops nothing.
    """
    wanted_m = np.asarray(wanted_m, dtype=np.float64)
    free_m = (
        cast_rays(xy_m, direction, obstacle_map.boundary_discs, wanted_m + margin_m + 1e-9)
        - margin_m
    )
    blocked = (free_m < wanted_m) & (wanted_m > 0)
    blocked &= ~obstacle_map.is_occupied(xy_m)
    moved = np.where(blocked, np.maximum(free_m - 1e-6, 0.0), wanted_m)
    return moved, blocked
