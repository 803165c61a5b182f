"""``deepmotion decide``: choose a trained deepmotion_plus's decision settings on validation
scenes by a rule written down before (:mod:`deepmotion.pipeline.decide`)."""

from __future__ import annotations

import argparse
import json

from deepmotion.cli.sim_options import add_decision_option, decision_settings, setting_value
from deepmotion.data.paths import DATA_HELP
from deepmotion.errors import DeepMotionError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "decide",
        help="choose deepmotion_plus's decision settings on validation scenes",
        description="Drive a deepmotion_plus checkpoint on every person of validation scenes "
        "with each combination of the --grid values (and the fixed --plus-setting ones), and "
        "choose by the rule: the lowest mean DTW among the combinations with median pace in "
        "--pace-band, goals >= --min-goals and contacts at 0.2 m at most --contact-factor "
        "times the recorded people's (human_replay's, or --contact-floor per episode); if none "
        "passes, the lowest mean DTW (said). Scenes with test people of the checkpoint's split "
        "are refused. Writes every candidate's figures and the choice to --out (JSON) and "
        "prints the --plus-setting flags to evaluate the test scenes with.",
    )
    p.add_argument("--checkpoint", required=True, help="a deepmotion_plus checkpoint (.pt)")
    p.add_argument("--data", nargs="+", required=True, help=f"{DATA_HELP}; the validation scenes")
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        required=True,
        metavar="NAME=V1,V2,...",
        help="a decision setting and the values to try (repeat for several: every combination "
        "is tried), e.g. follow_pace=true,false goal_cone_deg=none,90",
    )
    add_decision_option(p)
    p.add_argument("--test-people", type=int, default=None, metavar="N",
                   help="a seeded subset of N people (default: all)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="--test-people and bootstrap seed")
    p.add_argument(
        "--pace-band",
        type=float,
        nargs=2,
        default=(0.85, 1.15),
        metavar=("LOW", "HIGH"),
        help="the median pace (robot steps / person steps) a choice must lie in (default "
        "0.85 1.15)",
    )
    p.add_argument(
        "--min-goals",
        type=float,
        default=0.99,
        help="the share of goals reached a choice must reach (default 0.99)",
    )
    p.add_argument(
        "--contact-factor",
        type=float,
        default=2.0,
        help="contacts at 0.2 m at most this times the recorded people's (default 2)",
    )
    p.add_argument(
        "--contact-floor",
        type=float,
        default=0.02,
        help="... or this many per episode where theirs is lower (default 0.02)",
    )
    p.add_argument("--out", required=True, help="the JSON file to write (a new file)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=run)


def parse_grid(items: list[str]) -> dict[str, list[object]]:
    """``NAME=V1,V2`` items as {name: [values]}; names must be decision settings."""
    grid: dict[str, list[object]] = {}
    for item in items:
        name, sep, values = item.partition("=")
        name = name.strip()
        if not sep or not values.strip():
            raise DeepMotionError(f"--grid expects NAME=V1,V2,..., got {item!r}")
        decision_settings([f"{name}={v}" for v in values.split(",")])  # names checked there
        if name in grid:
            raise DeepMotionError(f"--grid {name} given twice")
        grid[name] = [setting_value(v) for v in values.split(",")]
    return grid


def _flags(settings: dict) -> str:
    def text(v: object) -> str:
        return "none" if v is None else str(v).lower() if isinstance(v, bool) else str(v)

    return " ".join(f"--plus-setting {k}={text(v)}" for k, v in settings.items())


def run(args: argparse.Namespace) -> int:
    from deepmotion.data.paths import resolve_data
    from deepmotion.data.scene import load_scenes
    from deepmotion.io import output_file, write_json
    from deepmotion.pipeline.decide import DecisionRule, decide

    grid = parse_grid(args.grid)
    fixed = decision_settings(args.plus_setting)
    rule = DecisionRule(tuple(args.pace_band), args.min_goals, args.contact_factor,
                        args.contact_floor)  # fmt: skip
    with output_file(args.out, overwrite=args.overwrite) as out:
        scenes = load_scenes(resolve_data(args.data))

        def show(row: dict) -> None:
            mark = "passes" if row["passes"] else "fails the rule"
            print(f"{json.dumps(row['settings'])}: DTW {row['dtw']:.2f} m, pace {row['pace']:.2f}, "
                  f"goals {row['goals']:.1%}, contacts 0.2 m {row['contacts_close']:.3f} ({mark})",
                  flush=True)  # fmt: skip

        record = decide(args.checkpoint, scenes, grid, fixed=fixed, rule=rule,
                        test_people=args.test_people, seed=args.seed, on_candidate=show)  # fmt: skip
        write_json(out, record)
    print(f"recorded people's contacts at 0.2 m {record['people_contacts_close']:.3f} "
          f"(limit {record['contact_limit']:.3f}); chosen by {record['chosen_by']}:")  # fmt: skip
    print(_flags(record["chosen"]))
    return 0
