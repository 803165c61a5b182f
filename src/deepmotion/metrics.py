"""The closed-loop metrics (SPD, DTW, proximity, ...), as ``deepmotion.metrics.spd(a, b)`` etc.

The implementations live in :mod:`deepmotion.evaluation.metrics`; this module is their public
short name.
"""

from deepmotion.evaluation.metrics import (
    bootstrap_ci,
    collisions,
    dtw,
    proximity_m,
    spd,
    summarize,
    target_reached,
    wall_collisions,
)

__all__ = [
    "bootstrap_ci",
    "collisions",
    "dtw",
    "proximity_m",
    "spd",
    "summarize",
    "target_reached",
    "wall_collisions",
]
