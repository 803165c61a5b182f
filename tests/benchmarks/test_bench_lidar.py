"""pytest-benchmark: LiDAR throughput (disabled by default; run with --benchmark-enable).

With benchmarks disabled these still run once, so they also check the benchmark code works.
"""

from __future__ import annotations

from deepmotion.benchmarks.lidar import bench_lidar
from deepmotion.simulator.lidar import LidarConfig, people_around, scan_batch, scene_walls


def test_bench_lidar_reports_a_figure(synthetic_scene) -> None:
    result = bench_lidar(synthetic_scene, batch=16, repeats=2)
    assert result["batch"] == 16 and result["scans_per_s"] > 0
    assert len(result["times_s"]) == 2


def test_lidar_batch_256_benchmark(benchmark, synthetic_scene) -> None:
    track = synthetic_scene.track(synthetic_scene.people[0])
    import numpy as np

    rows = np.arange(256) % len(track)
    xy = track.xy_m[rows]
    people_xy, present = people_around(
        synthetic_scene, track.frames[rows], np.full(256, track.person_id)
    )
    scans = benchmark(
        scan_batch, scene_walls(synthetic_scene), xy, people_xy, present, LidarConfig()
    )
    assert scans.shape == (256, 360)
