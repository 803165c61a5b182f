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


def test_bench_lidar_times_both_casters_and_says_how_far_apart_they_are(seq_hotel) -> None:
    result = bench_lidar(seq_hotel, batch=32, repeats=2, casters=("exact", "fast"))
    exact, fast = result["casters"]["exact"], result["casters"]["fast"]
    assert result["scans_per_s"] == exact["scans_per_s"] > 0 and fast["scans_per_s"] > 0
    assert len(fast["times_s"]) == 2 and fast["table_mb"] > 1 and fast["table_build_s"] > 0
    assert 0.97 <= fast["within_1cm"] < 1 and fast["p99_error_m"] <= 0.02


def test_bench_lidar_cli_prints_the_fast_caster(synthetic_dir, capsys) -> None:
    from deepmotion.cli.main import main

    argv = ["bench", "lidar", "--data", str(synthetic_dir), "--batch", "8", "--repeats", "1"]
    assert main([*argv, "--caster", "fast"]) == 0
    out = capsys.readouterr().out
    assert " fast " in out and " exact " not in out and "fast table:" in out
    assert main(argv) == 0  # default: both, and the ratio
    out = capsys.readouterr().out
    assert " exact " in out and "x the exact caster" in out
