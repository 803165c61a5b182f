"""``deepmotion train``: train one learned method on the people of the training split."""

from __future__ import annotations

import argparse
from pathlib import Path

from deepmotion.data.paths import resolve_data
from deepmotion.data.scene import load_scenes
from deepmotion.data.split import Split
from deepmotion.models.registry import METHODS, is_recurrent
from deepmotion.training.train import TrainConfig, train_run


def register(sub: argparse._SubParsersAction) -> None:
    defaults = TrainConfig()
    p = sub.add_parser(
        "train",
        help="train a network by imitation (writes best.pt, last.pt, metrics.json, split.json)",
        description="Train one network on a seeded 2/3 of the people (pooled over the scenes) "
        "and report open-loop test figures every epoch.",
    )
    p.add_argument("--method", required=True, choices=METHODS, help="the network to train")
    p.add_argument(
        "--data", nargs="+", help="scene folders (default: $DEEPMOTION_DATA or the cache)"
    )
    p.add_argument(
        "--out", required=True, help="run folder (must not hold another run unless --resume)"
    )
    p.add_argument(
        "--epochs", type=int, default=defaults.epochs, help=f"at most (default {defaults.epochs})"
    )
    p.add_argument(
        "--patience",
        type=int,
        default=defaults.patience,
        help="stop after this many epochs without a better validation loss",
    )
    p.add_argument(
        "--seed", type=int, default=defaults.seed, help="split, initialisation and order seed"
    )
    p.add_argument(
        "--sigma",
        type=float,
        default=defaults.sigma_bins,
        help="std of the Gaussian direction target, in bins (degrees)",
    )
    p.add_argument(
        "--batch",
        type=int,
        default=None,
        help=f"batch size: tracks for recurrent networks (default {defaults.batch_tracks}), "
        f"steps for the others (default {defaults.batch_steps})",
    )
    p.add_argument(
        "--max-people",
        type=int,
        default=None,
        help="use at most this many training people (and half as many test people)",
    )
    p.add_argument("--split", help="a split.json to use instead of the seeded split")
    p.add_argument("--threads", type=int, default=defaults.threads, help="torch CPU threads")
    p.add_argument("--no-rotate", action="store_true", help="switch off rotation augmentation")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run from last.pt")
    p.add_argument("--quiet", action="store_true", help="no progress bar or per-epoch lines")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    batch = {}
    if args.batch is not None:
        batch = {"batch_tracks" if is_recurrent(args.method) else "batch_steps": args.batch}
    config = TrainConfig(
        method=args.method,
        epochs=args.epochs,
        patience=args.patience,
        seed=args.seed,
        sigma_bins=args.sigma,
        max_people=args.max_people,
        threads=args.threads,
        rotate=not args.no_rotate,
        **batch,
    )
    scenes = load_scenes(resolve_data(args.data))
    split = Split.load(args.split) if args.split else None
    best = train_run(
        config, scenes, Path(args.out), split=split, progress=not args.quiet, resume=args.resume
    )
    print(best)
    return 0
