"""``deepmotion demo``: the whole pipeline in a minute or two on the built-in synthetic scene."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from deepmotion.pipeline.names import DEFAULT_SEED


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="try everything on a small synthetic scene (no download needed, a minute or two)",
        description="Writes a synthetic corridor scene, trains the five networks briefly, "
        "evaluates every method, prints the table and writes report.html. For the real experiment use "
        "'deepmotion data download' then 'deepmotion reproduce'.",
    )
    p.add_argument(
        "--out", default="deepmotion-demo", help="output folder (default: ./deepmotion-demo)"
    )
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="scene, split and training seed")
    p.add_argument("--overwrite", action="store_true", help="write into an existing --out folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from deepmotion.data.scene import load_scene
    from deepmotion.data.synthetic import write_synthetic_scene
    from deepmotion.evaluation.results import format_table
    from deepmotion.pipeline.outputs import open_out_dir
    from deepmotion.pipeline.reproduce import ReproduceConfig, run_reproduce

    with open_out_dir(args.out, overwrite=args.overwrite) as out:
        scene_dir = Path(out) / "data" / "synthetic"
        if not (scene_dir / "obsmat.txt").exists():
            write_synthetic_scene(scene_dir, seed=args.seed)
        scene = load_scene(scene_dir)
        print(
            f"synthetic scene: {len(scene.people)} people in a corridor with a pillar ({scene_dir})"
        )
        start = time.perf_counter()
        results = run_reproduce(
            [scene],
            out,
            ReproduceConfig.quick_config(args.seed),
            data_folders=[scene_dir],
            progress=not args.no_progress,
            command="demo",
        )
    print()
    print(format_table(results))
    print(
        f"\nFinished in {time.perf_counter() - start:.0f} s. Outputs in {out}/:\n"
        f"  report.html                open in a browser: the table, every episode played\n"
        f"                             back (robots, crowd, LiDAR rays), per-episode plots\n"
        f"  results.md, results.json   the table above, with 95 % intervals and the settings\n"
        f"  episodes.json              every row's figures per test episode\n"
        f"  figures/paths.png          robot paths next to the people's (start square, goal star)\n"
        f"  figures/scan.png           one LiDAR scan around the robot\n"
        f"  runs/METHOD/               each network's checkpoint and training curve\n"
        f"These are networks of 1 epoch (deepmotion_plus: 2 short rounds) on a toy scene, not\n"
        f"comparable with the paper's Table I; for the paper's experiment run\n"
        f"  deepmotion data download && deepmotion reproduce --out runs/reproduce"
    )
    return 0
