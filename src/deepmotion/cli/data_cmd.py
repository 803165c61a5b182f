"""``deepmotion data check|synthetic``: inspect scenes, write the synthetic scene."""

from __future__ import annotations

import argparse
import json

from deepmotion.data.check import format_table, summarize
from deepmotion.data.paths import resolve_data
from deepmotion.data.scene import load_scenes
from deepmotion.data.synthetic import write_synthetic_scene


def register(sub: argparse._SubParsersAction) -> None:
    data = sub.add_parser("data", help="check, download or generate scenes")
    data_sub = data.add_subparsers(dest="data_command", metavar="ACTION", required=True)

    check = data_sub.add_parser("check", help="load scenes and print their statistics")
    check.add_argument("folders", nargs="*", help="scene folders (default: $DEEPMOTION_DATA)")
    check.add_argument("--json", action="store_true", help="print JSON instead of a table")
    check.set_defaults(func=run_check)

    syn = data_sub.add_parser("synthetic", help="write the built-in synthetic scene")
    syn.add_argument("--out", required=True, help="folder to create (must not hold a scene)")
    syn.add_argument("--seed", type=int, default=0)
    syn.set_defaults(func=run_synthetic)


def run_check(args: argparse.Namespace) -> int:
    scenes = load_scenes(resolve_data(args.folders))
    rows = [summarize(s) for s in scenes]
    if args.json:
        print(json.dumps([r.as_dict() for r in rows], indent=2))
    else:
        print(format_table(rows))
    return 0


def run_synthetic(args: argparse.Namespace) -> int:
    folder = write_synthetic_scene(args.out, seed=args.seed)
    print(f"wrote a synthetic scene to {folder}")
    return 0
