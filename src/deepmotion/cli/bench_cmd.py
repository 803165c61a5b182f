"""``deepmotion bench``: throughput and latency figures, printed and written as JSON."""

from __future__ import annotations

import argparse
import json

from deepmotion.benchmarks.lidar import bench_lidar
from deepmotion.data.paths import resolve_data
from deepmotion.data.scene import load_scenes
from deepmotion.io import write_json


def register(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser("bench", help="measure simulator and network speed")
    bench_sub = bench.add_subparsers(dest="bench_command", metavar="WHAT", required=True)
    lidar = bench_sub.add_parser("lidar", help="LiDAR scans per second for a batch of robots")
    lidar.add_argument("--data", nargs="*", help="scene folders (default: $DEEPMOTION_DATA)")
    lidar.add_argument("--batch", type=int, default=256)
    lidar.add_argument("--range-m", type=float, default=30.0)
    lidar.add_argument("--repeats", type=int, default=7)
    lidar.add_argument("--out", help="write the results to this JSON file")
    lidar.set_defaults(func=run_lidar)


def run_lidar(args: argparse.Namespace) -> int:
    results = []
    for scene in load_scenes(resolve_data(args.data)):
        r = bench_lidar(scene, batch=args.batch, range_m=args.range_m, repeats=args.repeats)
        print(
            f"{r['scene']:<16} batch {r['batch']:>4}  range {r['range_m']:>4.0f} m  "
            f"{r['scans_per_s']:>9.0f} scans/s  (median of {r['repeats']}, {r['wall_discs']} wall discs)"
        )
        results.append(r)
    if args.out:
        write_json(args.out, {"lidar": results})
    print(json.dumps({"scans_per_s": {r["scene"]: round(r["scans_per_s"]) for r in results}}))
    return 0
