"""``deepmotion reproduce``: the paper's Table I end to end (train, evaluate, report)."""

from __future__ import annotations

import argparse
import dataclasses
import time

from deepmotion.data.paths import resolve_data
from deepmotion.data.scene import load_scenes
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.results import format_table
from deepmotion.pipeline.outputs import open_out_dir
from deepmotion.pipeline.reproduce import ReproduceConfig, run_reproduce


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="train the networks and evaluate every method (the paper's Table I and ours)",
        description="Trains deepmotion_lstm, deepmotion_conv, grp, emp and deepmotion_plus on a "
        "seeded 2/3 split, evaluates them and the baselines (dwa, sfm, straight_line, "
        "straight_line_oracle, human_replay) at 30 m, deepmotion_plus and deepmotion_lstm again "
        "at 6 m and every network with a people-blind LiDAR (rows METHOD@blind), compares every "
        "row with straight_line episode by episode and on the interaction subset, and writes "
        "results.json, results.md and figures into --out.",
    )
    p.add_argument(
        "--data",
        nargs="*",
        help="scene folders (default: $DEEPMOTION_DATA, else the "
        "cache filled by 'deepmotion data download')",
    )
    p.add_argument("--out", required=True, help="output folder (new or empty)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="1 epoch per paper network, rounds of 3 and 2 epochs for deepmotion_plus, on a "
        "subset of people: a smoke run of the whole pipeline",
    )
    p.add_argument(
        "--seed", type=int, default=ReproduceConfig.seed, help="split, training and bootstrap seed"
    )
    p.add_argument(
        "--epochs",
        type=int,
        help="training epochs per paper network (default: training's; deepmotion_plus trains "
        "in rounds, see --plus-round-epochs)",
    )
    p.add_argument(
        "--plus-round-epochs",
        type=int,
        nargs="+",
        metavar="E",
        help="deepmotion_plus: the epochs of round 0, then of each rollout round "
        "(default: its trainer's)",
    )
    p.add_argument(
        "--train-minutes",
        type=float,
        help="optional wall-clock cap for the five trainings together, for slow machines "
        "(default: none, so that the same seed gives the same numbers)",
    )
    p.add_argument(
        "--test-people", type=int, help="evaluate a seeded subset of this many test people"
    )
    p.add_argument(
        "--max-steps",
        type=int,
        help=f"episode step limit (default {ReproduceConfig.max_steps})",
    )
    p.add_argument("--overwrite", action="store_true", help="write into an existing --out folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    folders = resolve_data(args.data)
    config = (
        ReproduceConfig.quick_config(args.seed) if args.quick else ReproduceConfig(seed=args.seed)
    )
    for flag, field, value in (
        ("--epochs", "epochs", args.epochs),
        ("--test-people", "max_test_people", args.test_people),
        ("--max-steps", "max_steps", args.max_steps),
    ):
        if value is not None:
            if value < 1:
                raise DeepMotionError(f"{flag} must be >= 1, got {value}")
            config = dataclasses.replace(config, **{field: value})
    if args.plus_round_epochs is not None:
        if min(args.plus_round_epochs) < 0 or sum(args.plus_round_epochs) < 1:
            raise DeepMotionError(
                f"--plus-round-epochs needs epochs >= 0 and at least one in all, got "
                f"{' '.join(map(str, args.plus_round_epochs))}"
            )
        config = dataclasses.replace(config, plus_round_epochs=tuple(args.plus_round_epochs))
    if args.train_minutes is not None:
        if args.train_minutes < 0:
            raise DeepMotionError(f"--train-minutes must be >= 0, got {args.train_minutes}")
        config = dataclasses.replace(config, train_minutes=args.train_minutes or None)
    scenes = load_scenes(folders)
    start = time.perf_counter()
    with open_out_dir(args.out, overwrite=args.overwrite) as out:
        results = run_reproduce(
            scenes, out, config, data_folders=folders, progress=not args.no_progress
        )
    print(format_table(results))
    print(
        f"\ndone in {time.perf_counter() - start:.0f} s; results in {out}/results.md, "
        f"{out}/results.json, figures in {out}/figures/"
    )
    return 0
