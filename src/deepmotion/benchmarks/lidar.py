"""LiDAR throughput: scans per second for a batch of robots at recorded positions, with the
exact caster and (for maps) the fast one, timed alternately."""

from __future__ import annotations

import statistics
import time

import numpy as np

from deepmotion.benchmarks.inputs import recorded_rows
from deepmotion.data.obstacles import Discs
from deepmotion.data.scene import Scene
from deepmotion.simulator.beam_table import build_beam_table
from deepmotion.simulator.constants import LIDAR_RANGE_M
from deepmotion.simulator.lidar import LidarConfig, people_around, scan_batch, scene_walls


def bench_lidar(
    scene: Scene,
    *,
    batch: int = 256,
    range_m: float = LIDAR_RANGE_M,
    repeats: int = 7,
    seed: int = 0,
    casters: tuple[str, ...] = ("exact",),
) -> dict:
    """Scans/s for ``batch`` robots placed at random annotated (frame, position) rows, for each
    of ``casters`` (timed in turn within every repeat, after one untimed warm-up that also
    builds the fast caster's table). The first caster's figures are the top-level keys; every
    caster's are under ``"casters"``, and the fast one's also say its table's build time and
    memory and how far its scans lie from the exact ones."""
    frames, xy, owner, _ = recorded_rows(scene, batch, np.random.default_rng(seed))
    walls = scene_walls(scene)
    people_xy, present = people_around(scene, frames, owner)
    configs = {c: LidarConfig(range_m=range_m, caster=c) for c in casters}
    scans = {c: scan_batch(walls, xy, people_xy, present, cfg) for c, cfg in configs.items()}
    times: dict[str, list[float]] = {c: [] for c in casters}
    for _ in range(repeats):
        for c, cfg in configs.items():
            start = time.perf_counter()
            scan_batch(walls, xy, people_xy, present, cfg)
            times[c].append(time.perf_counter() - start)
    per_caster = {}
    for c in casters:
        median = statistics.median(times[c])
        per_caster[c] = {"median_s": median, "scans_per_s": batch / median, "times_s": times[c]}
    if "fast" in casters:
        per_caster["fast"].update(_fast_extras(walls, scans, range_m))
    first = per_caster[casters[0]]
    return {
        "benchmark": "lidar",
        "scene": scene.name,
        "batch": batch,
        "range_m": range_m,
        "wall_discs": len(walls),
        "repeats": repeats,
        "caster": casters[0],
        "median_s": first["median_s"],
        "scans_per_s": first["scans_per_s"],
        "times_s": first["times_s"],
        "casters": per_caster,
    }


def _fast_extras(walls: Discs, scans: dict[str, np.ndarray], range_m: float) -> dict:
    """The fast table's build time (s, a fresh build) and memory (MB), and, when the exact
    scans were taken too, the fast ones' largest and 99th-percentile distance from them (m)
    and the share of beams within 1 cm."""
    start = time.perf_counter()
    table = build_beam_table(walls, LidarConfig().n_beams)
    out = {"table_build_s": time.perf_counter() - start, "table_mb": table.nbytes / 1e6}
    if "exact" in scans:
        error = np.abs(scans["fast"] - scans["exact"])
        out.update(
            max_error_m=float(error.max()),
            p99_error_m=float(np.quantile(error, 0.99)),
            within_1cm=float(np.mean(error <= 0.01)),
        )
    return out
