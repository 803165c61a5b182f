"""``deepmotion evaluate``: closed-loop metrics of one checkpoint or one non-learned method."""

from __future__ import annotations

import argparse

from deepmotion.cli.run_options import add_detour_option, add_route_option
from deepmotion.data.paths import resolve_data
from deepmotion.data.scene import load_scenes
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.baselines import BASELINES
from deepmotion.evaluation.results import format_table
from deepmotion.pipeline.evaluate import (
    SPLIT_SIDES,
    EvaluateRequest,
    plan_evaluate,
    run_evaluate,
)
from deepmotion.pipeline.outputs import open_out_dir
from deepmotion.pipeline.reproduce import LEARNED as NETWORK_KEYS
from deepmotion.simulator.config import CROWD_MODES, SimConfig


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate",
        help="run a trained network or a baseline through the replay simulator and score it",
        description="Closed-loop evaluation (SPD, DTW, proximity, collisions, target) with 95 % "
        "bootstrap intervals; writes results.json, results.md and figures into --out.",
    )
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--checkpoint", help="a checkpoint written by 'deepmotion train'")
    which.add_argument(
        "--method",
        metavar="BASELINE",
        help=f"a non-learned method: {', '.join(BASELINES)} (a network is evaluated from its "
        "--checkpoint or --onnx file)",
    )
    which.add_argument(
        "--onnx",
        help="a network exported by 'deepmotion export', run with ONNX Runtime (its test split "
        "is the one --seed makes, as for baselines: reproduce's with the same seed)",
    )
    p.add_argument(
        "--data",
        nargs="*",
        help="scenes: EWAP folders, four-column files or folders of them (default: $DEEPMOTION_DATA)",
    )
    p.add_argument(
        "--split",
        choices=SPLIT_SIDES,
        default=EvaluateRequest.split_side,
        help="test: the checkpoint's saved test people (baselines: a split made with --seed); "
        "all: every person of the scenes",
    )
    p.add_argument(
        "--lidar-range",
        "--lidar-range-m",
        dest="lidar_range_m",
        type=float,
        default=SimConfig.lidar_range_m,
        help=f"LiDAR range in metres (default {SimConfig.lidar_range_m:g})",
    )
    p.add_argument(
        "--max-steps",
        type=int,
        default=SimConfig.max_steps,
        help=f"episode step limit (default {SimConfig.max_steps})",
    )
    p.add_argument(
        "--crowd",
        choices=CROWD_MODES,
        default=SimConfig.crowd,
        help="the other people: replay (as recorded, default) or reactive (simulated from "
        "their recorded starts and goals, making way for the robot; adds the disturbance)",
    )
    p.add_argument(
        "--people-blind",
        action="store_true",
        help="a LiDAR that sees the static map only (reproduce's METHOD@blind rows); contacts "
        "and gaps still count the people",
    )
    add_route_option(p)
    add_detour_option(p)
    p.add_argument(
        "--seed",
        type=int,
        default=EvaluateRequest.seed,
        help="split seed (ONNX, baselines) and bootstrap seed (default 0)",
    )
    p.add_argument("--out", required=True, help="output folder (new or empty)")
    p.add_argument("--overwrite", action="store_true", help="write into an existing --out folder")
    p.add_argument("--no-figures", action="store_true", help="skip the path figure")
    p.set_defaults(func=run)


def check_baseline(method: str | None) -> None:
    """A one-line error for a ``--method`` that is not a baseline, saying where networks go."""
    if method is not None and method not in BASELINES:
        hint = (
            f" {method} is a network: pass its checkpoint, e.g. --checkpoint "
            f"runs/reproduce/runs/{method}/best.pt"
            if method in NETWORK_KEYS
            else ""
        )
        raise DeepMotionError(
            f"--method takes a non-learned method ({', '.join(BASELINES)}), got {method!r}.{hint}"
        )


def run(args: argparse.Namespace) -> int:
    check_baseline(args.method)
    if args.max_steps < 1 or args.lidar_range_m <= 0:
        raise DeepMotionError("--max-steps must be >= 1 and --lidar-range > 0")
    request = EvaluateRequest(
        checkpoint=args.checkpoint,
        onnx=args.onnx,
        method=args.method,
        split_side=args.split,
        seed=args.seed,
        sim=SimConfig(
            lidar_range_m=args.lidar_range_m,
            max_steps=args.max_steps,
            crowd=args.crowd,
            lidar_sees_people=not args.people_blind,
            route=args.route,
        ),
        figures=not args.no_figures,
        detour=not args.no_detour,
    )
    folders = resolve_data(args.data)
    scenes = load_scenes(folders)
    plan = plan_evaluate(request, scenes)  # input errors before any folder is made
    with open_out_dir(args.out, overwrite=args.overwrite) as out:
        results, ev = run_evaluate(request, scenes, out, data_folders=folders, plan=plan)
    print(format_table(results))
    print(
        f"\n{ev.summary['n']} episodes in {ev.seconds:.1f} s; wrote {out / 'results.json'}, "
        f"{out / 'results.md'} and {out / 'report.html'} (open it in a browser: the table, "
        "every episode played back, per-episode plots)"
    )
    return 0
