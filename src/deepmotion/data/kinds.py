"""The kinds of agents a scene holds: pedestrians, and the other agents of shared walkways.

Only pedestrians are people the robot may replace and imitate (``Scene.usable_people``: the
splits, the training samples, the episodes, the Gymnasium environment). Every agent, whatever
its kind, is in ``Scene.frame_table``: it is in every LiDAR scan and counts for the contacts as
a moving obstacle. The EWAP and four-column sources hold pedestrians only; the Stanford Drone
Dataset labels its agents (:mod:`deepmotion.data.sdd`).
"""

from __future__ import annotations

PEDESTRIAN = "pedestrian"
# Every kind, pedestrians first; the others are moving obstacles, never imitated.
AGENT_KINDS = (PEDESTRIAN, "biker", "skater", "cart", "car", "bus")


def check_kind(kind: str) -> str:
    """``kind`` if it is one of :data:`AGENT_KINDS`, else a ValueError (a programming error:
    every loader maps its own labels onto these names and reports a bad label itself)."""
    if kind not in AGENT_KINDS:
        raise ValueError(f"unknown agent kind {kind!r}; expected one of {', '.join(AGENT_KINDS)}")
    return kind
