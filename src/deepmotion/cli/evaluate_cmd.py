"""``deepmotion evaluate``: closed-loop metrics of one or several rows (checkpoints, ONNX files,
your own policy classes, non-learned methods) on the same people, in one table.

Only argparse and the light option helpers are imported here: the parser is built for every
``--help``; the pipeline, torch and numpy are loaded when the command runs."""

from __future__ import annotations

import argparse
import sys

from deepmotion.cli.sim_options import (
    BASELINE_LIST,
    add_decision_option,
    add_detour_option,
    add_runtime_option,
    add_sim_options,
    decision_settings,
    sim_config,
)
from deepmotion.data.paths import DATA_HELP
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.row_keys import BASELINES, SPLIT_SIDES


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate",
        help="score trained networks, your own policies and baselines in one table",
        description="Closed-loop evaluation (SPD, DTW, proximity, collisions, target, pace) with "
        "95 % bootstrap intervals of every row given (--checkpoint, --onnx, --policy, --method, "
        "each taking one or more), all on the same people, with the paired differences to "
        "straight_line; writes results.json, results.md, episodes.json, report.html and "
        "figures into --out.",
    )
    rows = p.add_argument_group("rows (one or more of each; at least one row in all)")
    rows.add_argument(
        "--checkpoint",
        nargs="+",
        action="extend",
        default=[],
        metavar="FILE",
        help="checkpoints written by 'deepmotion train' or 'reproduce' (two of the same method "
        "are told apart by their file or folder name: deepmotion_lstm@run_a)",
    )
    rows.add_argument(
        "--onnx",
        nargs="+",
        action="extend",
        default=[],
        metavar="FILE",
        help="networks exported by 'deepmotion export', run with ONNX Runtime (rows METHOD@onnx)",
    )
    rows.add_argument(
        "--policy",
        nargs="+",
        action="extend",
        default=[],
        metavar="MODULE:CLASS",
        help="your own planner: package.module:Class or path/to/file.py:Class, called with no "
        "arguments to make a deepmotion.simulator.policy.Policy (name, reset, act; see "
        "docs/using.md); the row is named by its name",
    )
    rows.add_argument(
        "--method",
        nargs="+",
        action="extend",
        default=[],
        metavar="BASELINE",
        help=f"non-learned methods: {BASELINE_LIST} (a network is evaluated from its "
        "--checkpoint or --onnx file)",
    )
    p.add_argument(
        "--data",
        nargs="*",
        help=f"{DATA_HELP}; with --checkpoint and no --data, the scenes of the first "
        "checkpoint's split, found where it was trained",
    )
    p.add_argument(
        "--split",
        choices=SPLIT_SIDES,
        default=SPLIT_SIDES[0],
        help="test: the first checkpoint's saved test people (without one: a split made with "
        "--seed, the one train and reproduce make); all: every person of the scenes",
    )
    p.add_argument(
        "--test-people",
        type=int,
        default=None,
        metavar="N",
        help="a seeded subset of N of those people (as reproduce --test-people draws it with "
        "the same --seed; default: all of them)",
    )
    add_sim_options(
        p,
        {
            "lidar_range_m": "; another names the learned rows METHOD@6m, as reproduce's",
            "crowd": "adds the disturbance",
            "lidar_sees_people": " (learned rows are named METHOD@blind, as reproduce's)",
        },
    )
    add_detour_option(p)
    add_decision_option(p)
    add_runtime_option(p)
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="split seed (without a checkpoint), --test-people seed and bootstrap seed (default 0)",
    )
    p.add_argument("--out", required=True, help="output folder (new or empty)")
    p.add_argument("--overwrite", action="store_true", help="write into an existing --out folder")
    p.add_argument("--no-figures", action="store_true", help="skip the path figure")
    # No row at all is a usage error, as argparse's own (the rows are four options, any of them).
    p.set_defaults(func=run, usage_error=p.error)


def check_baselines(methods: list[str]) -> None:
    """A one-line error for a ``--method`` that is not a baseline, saying where networks go."""
    from deepmotion.pipeline.reproduce import LEARNED as NETWORK_KEYS

    for method in methods:
        if method in BASELINES:
            continue
        hint = (
            f" {method} is a network: pass its checkpoint, e.g. --checkpoint "
            f"runs/reproduce/runs/{method}/best.pt"
            if method in NETWORK_KEYS
            else ""
        )
        raise DeepMotionError(
            f"--method takes non-learned methods ({BASELINE_LIST}), got {method!r}.{hint}"
        )


def run(args: argparse.Namespace) -> int:
    from deepmotion.evaluation.results import format_table
    from deepmotion.pipeline.evaluate import EvaluateRequest, plan_evaluate, run_evaluate
    from deepmotion.pipeline.outputs import open_out_dir

    if not (args.checkpoint or args.onnx or args.policy or args.method):
        args.usage_error("give one or more rows: --checkpoint, --onnx, --policy or --method")
    check_baselines(args.method)
    request = EvaluateRequest(
        checkpoints=tuple(args.checkpoint),
        onnx=tuple(args.onnx),
        policies=tuple(args.policy),
        methods=tuple(args.method),
        split_side=args.split,
        seed=args.seed,
        test_people=args.test_people,
        sim=sim_config(args),
        figures=not args.no_figures,
        detour=not args.no_detour,
        decision=tuple(decision_settings(args.plus_setting).items()),
        runtime=args.runtime,
    )
    scenes, folders = load_data(args.data, request.checkpoints)
    plan = plan_evaluate(request, scenes)  # input errors before any folder is made
    n_episodes = sum(len(ids) for ids in plan.people.values())
    several = len(plan.rows) > 1
    if several:
        print(f"{len(plan.rows)} rows, each on the same {n_episodes} episodes", file=sys.stderr)

    def done(ev) -> None:
        if several:
            print(f"  {ev.key}: {ev.seconds:.1f} s", file=sys.stderr)

    with open_out_dir(args.out, overwrite=args.overwrite) as out:
        results, evaluations = run_evaluate(
            request, scenes, out, data_folders=folders, plan=plan, on_row=done
        )
    print(format_table(results))
    seconds = sum(ev.seconds for ev in evaluations.values())
    per_row = " per row" if several else ""
    print(
        f"\n{n_episodes} episodes{per_row} in {seconds:.1f} s; wrote {out / 'results.json'}, "
        f"{out / 'results.md'} and {out / 'report.html'} (open it in a browser: the table, "
        "every episode played back, per-episode plots)"
    )
    return 0


def load_data(data: list[str] | None, checkpoints: tuple[str, ...]) -> tuple[list, list]:
    """The scenes and their folders: ``--data``; without it, with a checkpoint, the scenes of
    the first checkpoint's split (said on stdout, with where they were found); else the
    default data."""
    from deepmotion.data.paths import resolve_data
    from deepmotion.data.scene import load_scenes

    if not data and checkpoints:
        from deepmotion.pipeline.evaluate import checkpoint_scenes

        found = checkpoint_scenes(checkpoints[0])
        names = ", ".join(sorted(s.name for s in found.scenes))
        print(
            f"scenes of {checkpoints[0]}'s split: {names} (from {found.found_in}: "
            f"{', '.join(map(str, found.folders))}; --data to choose others)"
        )
        return found.scenes, found.folders
    folders = resolve_data(data)
    return load_scenes(folders), folders
