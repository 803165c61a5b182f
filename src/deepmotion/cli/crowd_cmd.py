"""``deepmotion crowd calibrate|tune``: how far the reactive crowd is from the recordings, and
the tuning of its parameters on training scenes."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from typing import TYPE_CHECKING

from deepmotion.data.paths import DATA_HELP, resolve_data
from deepmotion.errors import DeepMotionError
from deepmotion.io import output_file, write_json
from deepmotion.simulator.constants import SIMULATED_CROWDS

if TYPE_CHECKING:  # the run functions import the simulator (numpy, scipy) themselves
    from deepmotion.simulator.calibrate import BreakdownRow, Calibration, Trial


def register(sub: argparse._SubParsersAction) -> None:
    crowd = sub.add_parser("crowd", help="calibrate or tune the reactive crowd")
    crowd_sub = crowd.add_subparsers(dest="crowd_command", metavar="ACTION", required=True)
    cal = crowd_sub.add_parser(
        "calibrate",
        help="simulate every person of each scene (nobody replaced) and compare with the recording",
        description="Simulates each scene's people with the reactive crowd, nobody replaced, "
        "and prints per scene the mean distance to the recorded positions at the same frames, "
        "the same at the people's last frames, the share who reached their goal, simulated over "
        "recorded time, contacts between simulated people per person (and the recording's), "
        "the error of walkers who ignore each other, and how far the distance between "
        "companions of an annotated group is from the recorded one.",
    )
    cal.add_argument("folders", nargs="*", help=DATA_HELP)
    cal.add_argument(
        "--crowd",
        choices=SIMULATED_CROWDS,
        default="reactive",
        help="the crowd model: reactive (the social force model, default), power_law (the "
        "same with the time-to-collision term, tuned; as --model power_law) or orca (ORCA; "
        "pip install 'deepmotion[orca]')",
    )
    cal.add_argument("--json", action="store_true", help="print JSON instead of a table")
    cal.add_argument(
        "--group-attraction",
        type=float,
        metavar="PER_S2",
        help="keep annotated groups together: the pull (m/s^2 per m) on a member beyond their "
        "recorded distance to the group's centroid (default: the crowd's, 0: off)",
    )
    cal.add_argument(
        "--breakdown",
        action="store_true",
        help="instead, where the error comes from: the straight line to the goal (at the "
        "preferred speed, and timed), the walkers who ignore each other and the crowd, each "
        "split into timing (along the line) and path (across it) parts (docs/crowd.md)",
    )
    _model_option(cal)
    cal.set_defaults(func=run_calibrate)
    tn = crowd_sub.add_parser(
        "tune",
        help="score a grid of crowd parameters on training scenes",
        description="Calibrates every setting of the grid (by default the model's own: for the "
        "social force person_a_mps2 x person_b_m x sidestep_factor x group_factor, 180 settings; "
        "see docs/crowd.md) on the given training scenes "
        "and prints them best first: the lowest mean error among the settings with no more "
        "contacts per person than the recording, on every scene.",
    )
    tn.add_argument("folders", nargs="+", help="training scenes (never the test scenes)")
    tn.add_argument(
        "--crowd",
        choices=SIMULATED_CROWDS,
        default="reactive",
        help="the crowd model to tune: reactive (the social force model, default), power_law "
        "(as --model power_law) or orca (ORCA's settings; pip install 'deepmotion[orca]')",
    )
    tn.add_argument(
        "--grid",
        nargs="+",
        metavar="NAME=V1,V2",
        help="the grid to score instead of the model's own: each NAME (a crowd parameter, e.g. "
        "k_m2, tau0_s, max_accel_mps2, person_a_mps2; with --crowd orca also time_horizon_s, "
        "neighbor_dist_m, max_neighbors, margin_m) with its values",
    )
    tn.add_argument("--top", type=int, default=10, help="settings to print (default 10)")
    tn.add_argument("--out", help="write every trial to this JSON file (a new file)")
    tn.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    _model_option(tn)
    tn.set_defaults(func=run_tune)


def _model_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model",
        choices=("social_force", "power_law"),
        default=None,
        help="the crowd's interaction: the social force alone (default; --crowd reactive of "
        "evaluate/reproduce) or with the time-to-collision power-law term (--crowd power_law; "
        "docs/crowd.md); tune's grid is the model's own",
    )


def _fmt(x: float, digits: int) -> str:
    return "–" if not math.isfinite(x) else f"{x:.{digits}f}"


def format_calibration(rows: list[Calibration]) -> str:
    """The rows as a plain-text table, one scene per line."""
    lines = [
        f"{'scene':<14} {'people':>6} {'error':>8} {'final':>8} {'reached':>8} "
        f"{'time':>6} {'contacts sim / rec':>19} {'ignoring':>9} {'groups':>8}"
    ]
    for r in rows:
        contacts = f"{r.contacts_per_person:.3f} / {r.recorded_contacts_per_person:.3f}"
        lines.append(
            f"{r.scene:<14} {r.people:>6} {_fmt(r.mean_error_m, 2):>6} m {_fmt(r.final_error_m, 2):>6} m "
            f"{100 * r.reached:>7.1f}% {_fmt(r.time_ratio, 2):>6} {contacts:>19} "
            f"{_fmt(r.free_error_m, 2):>7} m {_fmt(r.group_spacing_error_m, 2):>6} m"
        )
    return "\n".join(lines)


def format_breakdown(scene: str, rows: list[BreakdownRow]) -> str:
    """:func:`~deepmotion.simulator.calibrate.breakdown`'s rows of one scene as a table."""
    lines = [
        f"{scene}: {'walkers':<32} {'error':>7} {'along':>7} {'ahead':>7} {'across':>7} {'path':>7}"
    ]
    for r in rows:
        p = r.parts
        figures = (r.error_m, p.along_m, p.ahead_m, p.cross_m, p.path_m)
        lines.append(
            f"{'':<{len(scene) + 1}} {r.walkers:<32} "
            + " ".join(f"{_fmt(x, 3):>7}" for x in figures)
        )
    return "\n".join(lines)


def run_calibrate(args: argparse.Namespace) -> int:
    from deepmotion.data.scene import load_scenes
    from deepmotion.simulator.calibrate import calibrate
    from deepmotion.simulator.crowd import CROWD_MODELS
    from deepmotion.simulator.crowd_models import crowd_model_of

    scenes = load_scenes(resolve_data(args.folders))
    config = CROWD_MODELS[args.model] if args.model else crowd_model_of(args.crowd)
    if args.group_attraction is not None:
        config = dataclasses.replace(config, group_attraction_per_s2=args.group_attraction)
    if args.breakdown:
        from deepmotion.simulator.calibrate import breakdown

        parts = {s.name: breakdown(s, config, crowd=args.crowd) for s in scenes}
        if args.json:
            print(json.dumps({k: [r.as_dict() for r in v] for k, v in parts.items()}, indent=2))
        else:
            print("\n".join(format_breakdown(k, v) for k, v in parts.items()))
        return 0
    rows = [calibrate(s, config, crowd=args.crowd) for s in scenes]
    if args.json:
        model = {"crowd": dataclasses.asdict(config), "mode": args.crowd}
        if args.crowd == "orca":
            from deepmotion.simulator.orca_crowd import OrcaConfig

            model["orca"] = dataclasses.asdict(OrcaConfig())
        print(json.dumps({**model, "scenes": [r.as_dict() for r in rows]}, indent=2))
    else:
        print(format_calibration(rows))
    return 0


def _trial_line(trial: Trial) -> str:
    params = " ".join(f"{k}={v:g}" for k, v in trial.params.items())
    scenes = "  ".join(
        f"{c.scene} {c.mean_error_m:.3f} m {c.contacts_per_person:.3f}/"
        f"{c.recorded_contacts_per_person:.3f}"
        for c in trial.scenes
    )
    mark = "ok" if trial.feasible else "--"
    return f"{mark} {trial.objective_m:.3f} m  {params}  |  {scenes}"


def parse_grid(entries: list[str], crowd: str) -> dict[str, tuple[float, ...]]:
    """``--grid NAME=V1,V2 ...`` as a grid; a one-line error for a bad entry or name."""
    from deepmotion.simulator.calibrate import (
        CROWD_PARAMS,
        FORCE_PARAMS,
        ORCA_PARAMS,
        POWER_LAW_PARAMS,
    )

    known = FORCE_PARAMS + CROWD_PARAMS + POWER_LAW_PARAMS
    known += ORCA_PARAMS if crowd == "orca" else ()
    grid: dict[str, tuple[float, ...]] = {}
    for entry in entries:
        name, _, values = entry.partition("=")
        if name not in known:
            raise DeepMotionError(
                f"--grid: unknown parameter {name!r} for --crowd {crowd}; one of {', '.join(known)}"
            )
        try:
            grid[name] = tuple(float(v) for v in values.split(","))
        except ValueError:
            raise DeepMotionError(f"--grid expects NAME=V1,V2,... numbers, got {entry!r}") from None
    return grid


def run_tune(args: argparse.Namespace) -> int:
    if args.top < 1:
        raise DeepMotionError(f"--top must be >= 1, got {args.top}")
    crowd = args.crowd
    if args.model == "power_law":
        if crowd == "orca":
            raise DeepMotionError("--model power_law is not an ORCA crowd; drop --crowd orca")
        crowd = "power_law"
    grid = parse_grid(args.grid, crowd) if args.grid else None
    if args.out:
        with output_file(args.out, overwrite=args.overwrite, what="--out"):
            pass
    from deepmotion.data.scene import load_scenes
    from deepmotion.simulator.calibrate import default_grid, tune
    from deepmotion.simulator.crowd import CROWD_MODELS
    from deepmotion.simulator.crowd_models import crowd_model_of

    scenes = load_scenes(resolve_data(args.folders))
    base = CROWD_MODELS[args.model] if args.model else crowd_model_of(crowd)
    grid = grid or default_grid(crowd, base.model)
    trials = tune(
        scenes, grid, base, crowd=crowd, on_trial=lambda t: print(_trial_line(t), flush=True)
    )
    print(f"\nbest of {len(trials)} (ok: no more contacts than the recording on every scene):")
    for trial in trials[: args.top]:
        print(_trial_line(trial))
    if args.out:
        write_json(
            args.out,
            {
                "model": base.model,
                "crowd": crowd,
                "grid": {k: list(v) for k, v in grid.items()},
                "scenes": [s.name for s in scenes],
                "trials": [t.as_dict() for t in trials],
            },
        )
    return 0
