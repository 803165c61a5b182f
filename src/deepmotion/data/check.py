"""Per-scene statistics, as printed by ``deepmotion data check``."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from deepmotion.data.scene import Scene


@dataclass(frozen=True)
class SceneSummary:
    name: str
    people: int
    frames: int
    duration_s: float
    mean_speed_mps: float
    on_obstacles: float  # fraction of annotated positions on obstacle pixels

    def as_dict(self) -> dict:
        return asdict(self)


def summarize(scene: Scene) -> SceneSummary:
    return SceneSummary(
        name=scene.name,
        people=len(scene.people),
        frames=len(scene.frames),
        duration_s=scene.duration_s,
        mean_speed_mps=scene.mean_speed_mps(),
        on_obstacles=scene.positions_on_obstacles(),
    )


def format_table(rows: list[SceneSummary]) -> str:
    header = f"{'scene':<16} {'people':>6} {'frames':>6} {'duration':>9} {'speed':>10} {'on obstacles':>13}"
    lines = [header]
    for r in rows:
        lines.append(
            f"{r.name:<16} {r.people:>6} {r.frames:>6} {r.duration_s:>8.1f}s "
            f"{r.mean_speed_mps:>6.2f} m/s {100 * r.on_obstacles:>12.2f}%"
        )
    return "\n".join(lines)
