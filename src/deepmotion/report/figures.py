"""Static figures of the results: paths in the style of the paper's Figure 3, a LiDAR scan around
the robot, and training curves. matplotlib (Agg), PNG, written atomically.

Paths: the static map in grey, the start as a green disc, the goal as a red disc, the recorded
person's path in black and each method's path in its own colour; one panel per test person.
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.io import write_atomic
from deepmotion.simulator.accounting import EpisodeRecord
from deepmotion.simulator.lidar import beam_directions, scene_walls, simulate_scan

COLOURS = (
    "tab:blue",
    "tab:orange",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:cyan",
    "tab:olive",
    "tab:gray",
    "gold",
    "navy",
)


def save_png(fig: plt.Figure, path: str | Path, *, dpi: int = 110) -> Path:
    """Render ``fig`` to PNG in memory and write it atomically; closes the figure."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return write_atomic(path, buf.getvalue())


def draw_map(ax: plt.Axes, scene: Scene) -> None:
    """The scene's obstacle boundary (wall disc centres) as small grey points, world metres."""
    walls = scene_walls(scene).centres_m
    if len(walls):
        ax.scatter(walls[:, 0], walls[:, 1], s=2.0, c="0.45", marker=".", linewidths=0)
    ax.set_aspect("equal")


def _zoom(ax: plt.Axes, human_xy_m: np.ndarray, margin_m: float = 2.0) -> None:
    """Frame the person's path with a margin (m) of 2 m plus 15 % of its extent; methods that
    wander farther leave the frame (their dashed line shows the goal was missed)."""
    lo, hi = human_xy_m.min(axis=0), human_xy_m.max(axis=0)
    pad = margin_m + 0.15 * (hi - lo).max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)


def pick_figure_people(
    records: Sequence[EpisodeRecord], n: int, seed: int
) -> list[tuple[str, int]]:
    """A seeded pick of ``n`` of the records' people with tracks of at least 10 steps (else
    any), as sorted ``(scene, person id)`` pairs."""
    long = [(r.scene, r.person_id) for r in records if len(r.human_xy_m) >= 10]
    pool = long if len(long) >= n else [(r.scene, r.person_id) for r in records]
    order = np.random.default_rng(seed).permutation(len(pool))[:n]
    return sorted(pool[i] for i in order)


def plot_paths(
    scenes: Mapping[str, Scene],
    records: Mapping[str, Sequence[EpisodeRecord]],
    people: Sequence[tuple[str, int]],
    path: str | Path,
    *,
    columns: int = 3,
) -> Path:
    """One panel per ``(scene, person)`` with the person's path and each method's path.

    ``records`` maps a method key to its episode records (those not covering a person are
    skipped in that panel).
    """
    if not people:
        raise DeepMotionError("plot_paths: no people to draw")
    index = {key: {(r.scene, r.person_id): r for r in recs} for key, recs in records.items()}
    rows = int(np.ceil(len(people) / columns))
    cols = min(columns, len(people))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.8 * rows), squeeze=False)
    for ax, (scene_name, pid) in zip(axes.flat, people, strict=False):
        scene = scenes[scene_name]
        human = scene.track(pid).xy_m
        draw_map(ax, scene)
        ax.plot(human[:, 0], human[:, 1], "k-", lw=2.2, label="person", zorder=3)
        for colour, (key, by_person) in zip(COLOURS, index.items(), strict=False):
            rec = by_person.get((scene_name, pid))
            if rec is None or key == "human_replay":
                continue
            p = rec.path_xy_m
            style = "-" if rec.end == "goal" else "--"
            ax.plot(p[:, 0], p[:, 1], style, color=colour, lw=1.4, label=key, zorder=4)
        ax.scatter(*human[0], s=80, c="tab:green", zorder=5, label="start")
        ax.scatter(*human[-1], s=80, c="tab:red", zorder=5, label="goal")
        _zoom(ax, human)
        ax.set_title(f"{scene_name} person {pid}", fontsize=9)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(people) :]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(6, len(labels)), fontsize=8)
    fig.suptitle("Paths (dashed: goal not reached)", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.97))
    return save_png(fig, path)


def plot_scan(
    scene: Scene, person_id: int, path: str | Path, *, step: int = 0, range_m: float = 30.0
) -> Path:
    """The LiDAR scan at ``step`` of a person's recorded track, drawn around the robot."""
    track = scene.track(person_id)
    step = min(max(step, 0), len(track) - 1)
    xy = track.xy_m[step]
    scan = simulate_scan(scene, int(track.frames[step]), xy, person_id, range_m)
    ends = xy + scan[:, None] * beam_directions(len(scan))
    fig, ax = plt.subplots(figsize=(6, 6))
    draw_map(ax, scene)
    for end in ends[::2]:
        ax.plot([xy[0], end[0]], [xy[1], end[1]], color="tab:orange", lw=0.3, alpha=0.5)
    hit = scan < range_m
    ax.scatter(ends[hit, 0], ends[hit, 1], s=3, c="tab:red", label="returns")
    ids, others = scene.positions_at(int(track.frames[step]))
    others = others[ids != person_id]
    if len(others):
        ax.scatter(
            others[:, 0], others[:, 1], s=40, facecolors="none", edgecolors="k", label="people"
        )
    ax.scatter(*xy, s=60, c="tab:green", label="robot", zorder=5)
    view = min(range_m, 12.0)
    ax.set_xlim(xy[0] - view, xy[0] + view)
    ax.set_ylim(xy[1] - view, xy[1] + view)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(
        f"{scene.name} person {person_id}, step {step}: {len(scan)} beams, {range_m:g} m range",
        fontsize=9,
    )
    return save_png(fig, path)


def _curves(metrics: dict) -> dict[str, list[float]]:
    """Per-epoch numeric series of a training run's metrics.json, whatever its exact layout."""
    source = metrics
    for key in ("curve", "curves", "history", "epochs"):
        if key in metrics:
            source = metrics[key]
            break
    if isinstance(source, list) and source and isinstance(source[0], dict):
        keys = [k for k, v in source[0].items() if isinstance(v, int | float) and k != "epoch"]
        return {k: [float(row[k]) for row in source if k in row] for k in keys}
    if isinstance(source, dict):
        return {
            k: [float(x) for x in v]
            for k, v in source.items()
            if isinstance(v, list) and v and all(isinstance(x, int | float) for x in v)
        }
    return {}


def plot_training_curves(runs: Mapping[str, str | Path], path: str | Path) -> Path | None:
    """Loss curves of several training runs (``{method: metrics.json path}``) in one figure.

    Series whose name contains "loss" are drawn per method; returns None if there are none.
    """
    loaded = {}
    for key, file in runs.items():
        try:
            loaded[key] = _curves(json.loads(Path(file).read_text()))
        except (OSError, json.JSONDecodeError):
            continue
    series = sorted({name for c in loaded.values() for name in c if "loss" in name})
    if not series:
        return None
    fig, axes = plt.subplots(1, len(series), figsize=(4.5 * len(series), 3.5), squeeze=False)
    for ax, name in zip(axes.flat, series, strict=True):
        for colour, (key, curves) in zip(COLOURS, loaded.items(), strict=False):
            if curves.get(name):
                ax.plot(np.arange(1, len(curves[name]) + 1), curves[name], color=colour, label=key)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("epoch")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path)
