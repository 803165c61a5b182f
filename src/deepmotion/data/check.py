"""Per-scene statistics, as printed by ``deepmotion data check``.

For each scene: people (the pedestrians, every annotated id of an EWAP or four-column scene),
other agents (bikers, skaters, carts, cars, buses: moving obstacles; counted by kind in
``agents_by_kind``), annotated frames, duration (s), mean speed (m/s, the mean over the usable
people of each one's path length over duration), density (people present per annotated frame:
mean and max), the fraction of people who ever come within :data:`NEAR_M` (1 m, centre
distance) of somebody else (any agent) present at the same annotated frame (the interaction
subset's rule), and the fraction of annotated positions on obstacle pixels, or "no map" for a
scene without one.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from deepmotion.data.scene import Scene

NEAR_M = 1.0


@dataclass(frozen=True)
class SceneSummary:
    name: str
    people: int  # pedestrians
    frames: int
    duration_s: float
    mean_speed_mps: float
    density_mean: float  # people present per annotated frame, mean
    density_max: int  # ... and max
    near_fraction: float  # fraction of people ever within NEAR_M of another (centre distance)
    has_map: bool
    on_obstacles: float | None  # fraction of annotated positions on obstacle pixels; None: no map
    other_agents: int = 0  # agents that are not pedestrians (moving obstacles)
    agents_by_kind: dict[str, int] = field(default_factory=dict)  # every agent, by kind

    def as_dict(self) -> dict:
        return asdict(self)


def people_near_others(scene: Scene, within_m: float = NEAR_M) -> set[int]:
    """The ids of the people who, at some annotated frame, stand within ``within_m`` (centre
    distance, metres) of somebody else present at that frame.

    One k-d tree over every annotated position, lifted to 3-D by its frame (``z`` = the
    frame's row times a gap wider than ``within_m``, so people of different frames are never
    within it and those of one frame are exactly as far apart as in the plane): each
    position's nearest other position, in time about ``N log N`` for ``N`` positions, not the
    square of the people per frame.
    """
    from scipy.spatial import cKDTree

    per_query = 1_000_000  # positions per query of the tree (bounds the memory of its answers)
    table = scene.frame_table
    n_frames, width = table.ids.shape
    if n_frames == 0 or width < 2:
        return set()
    present = table.ids >= 0
    row = np.nonzero(present)[0]
    ids = table.ids[present]
    gap = 2.0 * within_m + 1.0
    points = np.column_stack([table.xy_m[present], row * gap])
    tree = cKDTree(points)
    near = np.zeros(len(points), dtype=bool)
    for lo in range(0, len(points), per_query):
        # the two nearest positions: the position itself and the nearest other one (either
        # may come first when two people share a position; then both are at distance 0)
        distance, _ = tree.query(
            points[lo : lo + per_query], k=2, distance_upper_bound=2.0 * within_m + 1e-9
        )
        near[lo : lo + per_query] = distance[:, 1] <= within_m
    return {int(p) for p in np.unique(ids[near])}


def summarize(scene: Scene) -> SceneSummary:
    """The statistics of one scene (see the module docstring)."""
    ids = scene.frame_table.ids
    people = scene.people
    pedestrian = ids >= 0
    if scene.other_agents:
        pedestrian &= np.isin(ids, people)
    present = pedestrian.sum(axis=1)
    near = people_near_others(scene)
    if scene.other_agents:
        near &= set(people)
    return SceneSummary(
        name=scene.name,
        people=len(people),
        frames=len(scene.frames),
        duration_s=scene.duration_s,
        mean_speed_mps=scene.mean_speed_mps() if scene.usable_people else 0.0,
        density_mean=float(present.mean()) if len(present) else 0.0,
        density_max=int(present.max()) if len(present) else 0,
        near_fraction=len(near) / max(len(people), 1),
        has_map=scene.has_map,
        on_obstacles=scene.positions_on_obstacles() if scene.has_map else None,
        other_agents=len(scene.other_agents),
        agents_by_kind=scene.agent_counts(),
    )


def format_table(rows: list[SceneSummary]) -> str:
    """The rows as a plain-text table, one scene per line."""
    width = max([16, *(len(r.name) for r in rows)])
    header = (
        f"{'scene':<{width}} {'people':>6} {'others':>6} {'frames':>6} {'duration':>9} "
        f"{'speed':>10} {'density mean/max':>16} {f'within {NEAR_M:g} m':>10} "
        f"{'on obstacles':>13}"
    )
    lines = [header]
    for r in rows:
        obstacles = "no map" if r.on_obstacles is None else f"{100 * r.on_obstacles:.2f}%"
        density = f"{r.density_mean:.1f} / {r.density_max}"
        lines.append(
            f"{r.name:<{width}} {r.people:>6} {r.other_agents:>6} {r.frames:>6} "
            f"{r.duration_s:>8.1f}s {r.mean_speed_mps:>6.2f} m/s {density:>16} "
            f"{100 * r.near_fraction:>9.1f}% {obstacles:>13}"
        )
    return "\n".join(lines)
