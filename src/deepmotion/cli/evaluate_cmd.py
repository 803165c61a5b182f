"""``deepmotion evaluate``: closed-loop metrics of one checkpoint or one non-learned method."""

from __future__ import annotations

import argparse
import dataclasses

from deepmotion import __version__
from deepmotion.data.paths import resolve_data
from deepmotion.data.scene import load_scenes
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.baselines import BASELINES, make_baseline, mean_speed_of_people
from deepmotion.evaluation.reproduce import check_out_dir, torch_threads
from deepmotion.evaluation.results import (
    build_results,
    format_table,
    write_episodes,
    write_results,
)
from deepmotion.evaluation.runner import evaluate_policy
from deepmotion.simulator.replay import SimConfig
from deepmotion.training.split import Split, split_people, usable_people


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate",
        help="run a trained network or a baseline through the replay simulator and score it",
        description="Closed-loop evaluation (SPD, DTW, proximity, collisions, target) with 95 %% "
        "bootstrap intervals; writes results.json, results.md and figures into --out.",
    )
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--checkpoint", help="a checkpoint written by 'deepmotion train'")
    which.add_argument("--method", choices=BASELINES, help="a non-learned method")
    which.add_argument(
        "--onnx",
        help="a network exported by 'deepmotion export', run with ONNX Runtime (its test split "
        "is the one --seed makes, as for baselines: reproduce's with the same seed)",
    )
    p.add_argument("--data", nargs="*", help="scene folders (default: $DEEPMOTION_DATA)")
    p.add_argument(
        "--split",
        choices=("test", "all"),
        default="test",
        help="test: the checkpoint's saved test people (baselines: a split made with --seed); "
        "all: every person of the scenes",
    )
    p.add_argument(
        "--lidar-range",
        "--lidar-range-m",
        dest="lidar_range_m",
        type=float,
        default=30.0,
        help="LiDAR range in metres (default 30)",
    )
    p.add_argument(
        "--max-steps",
        type=int,
        default=400,
        help="episode step limit (default 400, SPEC section 2)",
    )
    p.add_argument("--seed", type=int, default=0, help="split seed (baselines) and bootstrap seed")
    p.add_argument("--out", required=True, help="output folder (new or empty)")
    p.add_argument("--overwrite", action="store_true", help="write into an existing --out folder")
    p.add_argument("--no-figures", action="store_true", help="skip the path figure")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.max_steps < 1 or args.lidar_range_m <= 0:
        raise DeepMotionError("--max-steps must be >= 1 and --lidar-range > 0")
    folders = resolve_data(args.data)
    scenes = load_scenes(folders)
    out = check_out_dir(args.out, overwrite=args.overwrite)
    split: Split | None = None
    if args.checkpoint:
        from deepmotion.models.checkpoint import load_checkpoint, load_policy

        _, meta = load_checkpoint(args.checkpoint)
        split = meta.split
        if args.split == "test" and split is None:
            raise DeepMotionError(
                "the checkpoint holds no split; pass --split all", file=args.checkpoint
            )
        policy = load_policy(args.checkpoint)
        key = meta.method
    elif args.onnx:
        from deepmotion.models.onnx_policy import OnnxPolicy

        policy = OnnxPolicy(args.onnx)
        key = policy.name
        if args.split == "test":
            split = split_people(scenes, seed=args.seed)
    else:
        key = args.method
        if args.split == "test":
            split = split_people(scenes, seed=args.seed)
        train = (
            list(split.train) if split else [(s.name, p) for s in scenes for p in usable_people(s)]
        )
        policy = make_baseline(key, train_speed_mps=mean_speed_of_people(scenes, train))
    if args.split == "all":
        people = {s.name: usable_people(s) for s in scenes}
        split_json = {"side": "all", "people": people}
    else:
        assert split is not None
        people = split
        split_json = split.to_json()
    sim = SimConfig(lidar_range_m=args.lidar_range_m, max_steps=args.max_steps)
    with torch_threads(1):
        ev = evaluate_policy(policy, scenes, people, sim, key=key, seed=args.seed)
    results = build_results(
        {key: ev.summary},
        config={
            "command": "evaluate",
            "version": __version__,
            "checkpoint": args.checkpoint,
            "onnx": args.onnx,
            "method": key,
            "split_side": args.split,
            "seed": args.seed,
            "sim": dataclasses.asdict(sim),
            "data": [str(f) for f in folders],
        },
        split=split_json,
    )
    js, md = write_results(out, results, title=f"deepmotion evaluate: {key}")
    write_episodes(out, {key: ev.records})
    if not args.no_figures:
        from deepmotion.evaluation.reproduce import figure_people
        from deepmotion.report.figures import plot_paths

        chosen = figure_people({key: ev}, 6, args.seed)
        plot_paths(
            {s.name: s for s in scenes}, {key: ev.records}, chosen, out / "figures" / "paths.png"
        )
    print(format_table(results))
    print(f"\n{ev.summary['n']} episodes in {ev.seconds:.1f} s; wrote {js} and {md}")
    return 0
