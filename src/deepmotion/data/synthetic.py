"""A small synthetic scene in the EWAP layout: a corridor with a pillar and two opposing streams.

Used by the unit tests and the demo so that neither needs the ETH data. People are simulated
with a simple social force model of their own (goal attraction, mutual and wall repulsion), so
they slow down, swerve around the pillar and pass each other plausibly. Everything is seeded.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from deepmotion.errors import DeepMotionError
from deepmotion.io import output_dir, write_atomic


@dataclass(frozen=True)
class SyntheticSceneConfig:
    """Geometry in metres, times in seconds. The map has ``pixel_m`` metres per pixel."""

    length_m: float = 16.0
    width_m: float = 6.0
    wall_thickness_m: float = 0.3
    pillar_radius_m: float = 0.6
    pixel_m: float = 0.05
    n_people: int = 40
    duration_s: float = 80.0
    dt_s: float = 0.4
    frame_step: int = 10
    preferred_speed_mps: float = 1.3
    speed_spread_mps: float = 0.2


def _occupancy(config: SyntheticSceneConfig) -> np.ndarray:
    rows = int(round(config.width_m / config.pixel_m))
    cols = int(round(config.length_m / config.pixel_m))
    y = (rows - 1 - np.arange(rows))[:, None] * config.pixel_m  # row 0 is the top (largest y)
    x = np.arange(cols)[None, :] * config.pixel_m
    wall = (y < config.wall_thickness_m) | (y > config.width_m - config.wall_thickness_m)
    pillar = np.hypot(x - config.length_m / 2, y - config.width_m / 2) <= config.pillar_radius_m
    return wall | pillar


def homography(config: SyntheticSceneConfig, rows: int) -> np.ndarray:
    """``H @ [row, col, 1]`` = world ``(x, y, 1)``: x = col * pixel, y = (rows - 1 - row) * pixel."""
    p = config.pixel_m
    return np.array([[0.0, p, 0.0], [-p, 0.0, (rows - 1) * p], [0.0, 0.0, 1.0]])


def simulate_people(
    config: SyntheticSceneConfig, rng: np.random.Generator
) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """Tracks (person id, frame numbers, positions) of the two streams."""
    n_steps = int(config.duration_s / config.dt_s)
    margin = config.wall_thickness_m + 0.5
    starts_t = np.sort(rng.uniform(0, n_steps * 0.7, config.n_people)).astype(int)
    leftward = rng.random(config.n_people) < 0.5
    y0 = rng.uniform(margin, config.width_m - margin, config.n_people)
    y1 = np.clip(y0 + rng.normal(0, 0.8, config.n_people), margin, config.width_m - margin)
    x0 = np.where(leftward, config.length_m - 0.3, 0.3)
    x1 = np.where(leftward, 0.3, config.length_m - 0.3)
    v0 = config.preferred_speed_mps + rng.normal(0, config.speed_spread_mps, config.n_people)
    v0 = np.clip(v0, 0.6, 2.0)
    pos = np.stack([x0, y0], axis=1)
    goal = np.stack([x1, y1], axis=1)
    vel = np.zeros_like(pos)
    alive = np.zeros(config.n_people, bool)
    finished = np.zeros(config.n_people, bool)
    history: list[list[tuple[int, np.ndarray]]] = [[] for _ in range(config.n_people)]
    pillar = np.array([config.length_m / 2, config.width_m / 2])
    sub = 4
    h = config.dt_s / sub
    for t in range(n_steps):
        alive |= (starts_t == t) & ~finished
        for i in np.nonzero(alive)[0]:
            history[i].append((t, pos[i].copy()))
        for _ in range(sub):
            to_goal = goal - pos
            e = to_goal / np.maximum(np.linalg.norm(to_goal, axis=1, keepdims=True), 1e-9)
            force = (v0[:, None] * e - vel) / 0.5
            diff = pos[:, None, :] - pos[None, :, :]
            dist = np.linalg.norm(diff, axis=-1) + np.eye(config.n_people) * 1e6
            both = alive[:, None] & alive[None, :]
            push = np.where(both, 2.0 * np.exp((0.45 - dist) / 0.3), 0.0)
            force += np.sum(push[..., None] * diff / dist[..., None], axis=1)
            off = pos - pillar
            d_p = np.linalg.norm(off, axis=1, keepdims=True)
            force += 3.0 * np.exp((config.pillar_radius_m + 0.3 - d_p) / 0.3) * off / d_p
            low = pos[:, 1] - config.wall_thickness_m
            high = config.width_m - config.wall_thickness_m - pos[:, 1]
            force[:, 1] += 2.0 * np.exp((0.3 - low) / 0.2) - 2.0 * np.exp((0.3 - high) / 0.2)
            vel = np.where(alive[:, None], vel + h * force, 0.0)
            speed = np.linalg.norm(vel, axis=1, keepdims=True)
            vel = vel * np.minimum(1.0, 1.3 * v0[:, None] / np.maximum(speed, 1e-9))
            pos = pos + h * vel * alive[:, None]
        arrived = alive & (np.linalg.norm(goal - pos, axis=1) < 0.3)
        for i in np.nonzero(arrived)[0]:
            history[i].append((t + 1, pos[i].copy()))
        finished |= arrived
        alive &= ~arrived
    tracks = []
    for i, rows in enumerate(history):
        if len(rows) >= 3:
            frames = np.array([r[0] for r in rows]) * config.frame_step
            tracks.append((i + 1, frames, np.array([r[1] for r in rows])))
    return tracks


def write_synthetic_scene(
    folder: str | Path, *, seed: int = 0, config: SyntheticSceneConfig | None = None
) -> Path:
    """Write a synthetic scene (obsmat.txt, H.txt, map.png) into ``folder``; return the folder.

    The folder is created; it must be new or empty (nothing is overwritten), and is checked
    for writing before the scene is simulated.
    """
    config = config or SyntheticSceneConfig()
    folder = Path(folder)
    if folder.is_dir() and any(folder.iterdir()):
        what = "a scene" if (folder / "obsmat.txt").exists() else "files"
        raise DeepMotionError(
            f"already holds {what}; choose a new or empty folder (nothing was changed)",
            file=folder,
        )
    with output_dir(folder, what="--out"):
        _write_scene(folder, seed, config)
    return folder


def _write_scene(folder: Path, seed: int, config: SyntheticSceneConfig) -> None:
    rng = np.random.default_rng(seed)
    occupied = _occupancy(config)
    rows_px = occupied.shape[0]
    tracks = simulate_people(config, rng)
    lines = []
    for pid, frames, xy in tracks:
        dt = np.diff(frames) / config.frame_step * config.dt_s
        vel = np.vstack([np.diff(xy, axis=0) / dt[:, None], np.zeros((1, 2))])
        for f, p, v in zip(frames, xy, vel, strict=True):
            lines.append((f, pid, p[0], 0.0, p[1], v[0], 0.0, v[1]))
    lines.sort(key=lambda r: (r[0], r[1]))
    text = "".join("".join(f"{v:15.7e}" for v in row) + "\n" for row in lines)
    write_atomic(folder / "obsmat.txt", text.encode())
    h = homography(config, rows_px)
    write_atomic(
        folder / "H.txt", "".join(" ".join(f"{v:.8e}" for v in r) + "\n" for r in h).encode()
    )
    png = io.BytesIO()
    Image.fromarray((occupied * 255).astype(np.uint8)).save(png, format="PNG")
    write_atomic(folder / "map.png", png.getvalue())
