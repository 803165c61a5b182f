"""``deepmotion reproduce``: the paper's Table I end to end (train, evaluate, report), on a
seeded split of the people pooled over the scenes (default), from training scenes to test
scenes (``--train-data ... --test-data ...``) or leaving one scene out at a time
(``--leave-one-out``)."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path
from typing import TYPE_CHECKING

from deepmotion.cli.main import Terminated
from deepmotion.cli.run_options import add_run_options, executor_of, report_saved
from deepmotion.cli.sim_options import add_route_option, setting_value
from deepmotion.data.paths import DATA_HELP, resolve_data
from deepmotion.data.roles import DEFAULT_ROLES_FILE, SceneRoles
from deepmotion.errors import DeepMotionError
from deepmotion.pipeline.names import DEFAULT_SEED, LEARNED
from deepmotion.simulator.constants import CROWD_MODES, MAX_STEPS

if TYPE_CHECKING:  # the run functions import the pipeline (numpy, torch) themselves
    from deepmotion.pipeline.reproduce import ReproduceConfig


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="train the networks and evaluate every method (the paper's Table I and ours)",
        description="Trains deepmotion_lstm, deepmotion_conv, grp, emp and deepmotion_plus on a "
        "seeded 2/3 split, evaluates them and the baselines (dwa, sfm, straight_line, "
        "straight_line_oracle, human_replay) at 30 m, deepmotion_plus and deepmotion_lstm again "
        "at 6 m and every network with a people-blind LiDAR (rows METHOD@blind), compares every "
        "row with straight_line episode by episode and on the interaction subset, and writes "
        "results.json, results.md and figures into --out. With --train-data and --test-data "
        "the networks are trained on all people of the training scenes and every row is "
        "evaluated on all people of the test scenes; with --leave-one-out each scene in turn "
        "is the test scene of a fold trained on the others (a table per fold, and the mean).",
    )
    p.add_argument("--data", nargs="*", help=DATA_HELP)
    p.add_argument(
        "--train-data",
        nargs="+",
        metavar="PATH",
        help="cross-scene protocol: train every network on all usable people of these scenes "
        "(needs --test-data)",
    )
    p.add_argument(
        "--test-data",
        nargs="+",
        metavar="PATH",
        help="cross-scene protocol: evaluate every row on all usable people of these scenes "
        "(needs --train-data)",
    )
    p.add_argument(
        "--leave-one-out",
        action="store_true",
        help="one fold per scene of --data (train on the others, test on it) into "
        "OUT/folds/SCENE; OUT/results.json holds the mean over folds",
    )
    add_scenes_option(p)
    p.add_argument("--out", required=True, help="output folder (new or empty)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="1 epoch per paper network, rounds of 3 and 2 epochs for deepmotion_plus, on a "
        "subset of people: a smoke run of the whole pipeline",
    )
    p.add_argument(
        "--seed", type=int, default=DEFAULT_SEED, help="split, training and bootstrap seed"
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
    add_plus_options(p)
    p.add_argument(
        "--networks",
        nargs="+",
        choices=LEARNED,
        metavar="NAME",
        help=f"train and table only these networks (default: all, {' '.join(LEARNED)})",
    )
    p.add_argument(
        "--crowd",
        nargs="+",
        choices=CROWD_MODES,
        metavar="MODE",
        help="the worlds every row is evaluated in, a table each: replay (the recorded "
        "people, default) and/or the simulated crowds that make way (they add the "
        "disturbance): reactive (the social force model), power_law (the same with the "
        "time-to-collision power law), orca (ORCA; needs the orca extra). results.json keeps "
        "the first one's table (replay's, when given) in 'methods' and each other one's under "
        "its name, e.g. 'reactive' (its episodes in episodes_reactive.json)",
    )
    add_route_option(p)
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
        help=f"episode step limit (default {MAX_STEPS})",
    )
    p.add_argument("--overwrite", action="store_true", help="write into an existing --out folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_run_options(p)
    p.set_defaults(func=run)


def add_scenes_option(p: argparse.ArgumentParser) -> None:
    """``--scenes [SCENES_TOML]``: the roles of the scenes of --data (reproduce and sweep)."""
    p.add_argument(
        "--scenes",
        nargs="?",
        const=str(DEFAULT_ROLES_FILE),
        metavar="SCENES_TOML",
        help="scene roles: a TOML file naming the train, validation and test scenes among "
        "those of --data (without a file: the package's, for the ETH, UCY, Stanford Drone and "
        "Edinburgh scenes). Every early stop and best round is chosen on the validation "
        "scenes. Alone: train on the train scenes, test on the test scenes; with "
        "--leave-one-out: a fold per test scene, trained on the train scenes and the other "
        "test scenes",
    )


def add_plus_options(p: argparse.ArgumentParser) -> None:
    """deepmotion_plus's settings for many scenes (reproduce and sweep)."""
    p.add_argument(
        "--plus-states-per-scene",
        type=int,
        metavar="N",
        help="deepmotion_plus: train on N recorded steps per scene, drawn by difficulty (a "
        "person near, a turn), and their perturbed copies, instead of every step (default: "
        "every step)",
    )
    p.add_argument(
        "--plus-rollout-people",
        type=int,
        metavar="N",
        help="deepmotion_plus: each rollout round drives N training people per scene, a "
        "seeded draw (default: all)",
    )
    p.add_argument(
        "--plus-pace",
        action="store_true",
        help="deepmotion_plus: the crowd's pace (the speed of the people it sees, and how "
        "many) as an input of its direction and speed layers",
    )
    p.add_argument(
        "--plus-setting",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="deepmotion_plus: any model setting (PlusConfig, e.g. view_range_m=none, "
        "safety_weight=1) or trainer setting (PlusTrainConfig, e.g. mirror_fraction=0.5); "
        "repeat for several; values are numbers, true, false or none",
    )


def plus_settings(items: list[str]) -> tuple[dict[str, object], dict[str, object]]:
    """The model and the trainer settings of ``--plus-setting NAME=VALUE`` items."""
    from deepmotion.models.plus import PlusConfig
    from deepmotion.training.plus_train import PlusTrainConfig

    model_names = {f.name for f in dataclasses.fields(PlusConfig)}
    trainer_names = {f.name for f in dataclasses.fields(PlusTrainConfig)} - {"method", "seed"}
    model: dict[str, object] = {}
    trainer: dict[str, object] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise DeepMotionError(f"--plus-setting expects NAME=VALUE, got {item!r}")
        if name in model_names:
            model[name] = setting_value(value)
        elif name in trainer_names:
            trainer[name] = setting_value(value)
        else:
            raise DeepMotionError(
                f"--plus-setting: deepmotion_plus has no setting {name!r} (model: "
                f"{', '.join(sorted(model_names))}; trainer: {', '.join(sorted(trainer_names))})"
            )
    return model, trainer


def _protocol_args(args: argparse.Namespace) -> str:
    """Which protocol the flags ask for ("pooled_split", "cross_scene" or "leave_one_out"),
    or a one-line error for flags that do not go together."""
    cross = args.train_data is not None or args.test_data is not None
    if cross and (args.train_data is None or args.test_data is None):
        raise DeepMotionError("--train-data and --test-data go together; give both")
    if cross and args.data:
        raise DeepMotionError(
            "--data is for the default protocol and --leave-one-out; with "
            "--train-data and --test-data leave it out"
        )
    if cross and args.leave_one_out:
        raise DeepMotionError(
            "--leave-one-out takes its scenes from --data; it does not go "
            "with --train-data and --test-data"
        )
    if cross and args.scenes:
        raise DeepMotionError(
            "--scenes gives the scenes of --data their roles; it does not go with "
            "--train-data and --test-data"
        )
    if cross:
        return "cross_scene"
    if args.scenes and not args.leave_one_out:
        return "roles"
    return "leave_one_out" if args.leave_one_out else "pooled_split"


def training_config(args: argparse.Namespace, *, seed: int) -> ReproduceConfig:
    """The reproduce settings of ``--quick``, ``--epochs``, ``--test-people``, ``--max-steps``,
    ``--plus-round-epochs`` and the other ``--plus-*`` options (shared by ``reproduce`` and
    ``sweep``), each checked."""
    from deepmotion.pipeline.reproduce import ReproduceConfig, plus_config

    config = ReproduceConfig.quick_config(seed) if args.quick else ReproduceConfig(seed=seed)
    for flag, field, value in (
        ("--epochs", "epochs", args.epochs),
        ("--test-people", "max_test_people", args.test_people),
        ("--max-steps", "max_steps", args.max_steps),
        ("--plus-states-per-scene", "plus_recorded_per_scene", args.plus_states_per_scene),
        ("--plus-rollout-people", "plus_rollout_people_per_scene", args.plus_rollout_people),
    ):
        if value is not None:
            if value < 1:
                raise DeepMotionError(f"{flag} must be >= 1, got {value}")
            config = dataclasses.replace(config, **{field: value})
    model, trainer = plus_settings(args.plus_setting)
    if args.plus_pace:
        model["pace_features"] = True
    # replace() checks the model settings (ReproduceConfig.__post_init__); plus_config the
    # trainer's: a bad value is one error now, before any work.
    config = dataclasses.replace(
        config, plus_model=tuple(model.items()), plus_train=tuple(trainer.items())
    )
    plus_config(config)
    if args.plus_round_epochs is not None:
        if min(args.plus_round_epochs) < 0 or sum(args.plus_round_epochs) < 1:
            raise DeepMotionError(
                f"--plus-round-epochs needs epochs >= 0 and at least one in all, got "
                f"{' '.join(map(str, args.plus_round_epochs))}"
            )
        config = dataclasses.replace(config, plus_round_epochs=tuple(args.plus_round_epochs))
    return config


def run(args: argparse.Namespace) -> int:
    from deepmotion.data.scene import load_scenes
    from deepmotion.data.split import cross_scene_split
    from deepmotion.evaluation.results import format_table, load_results
    from deepmotion.pipeline.cross_scene import run_cross_scene, run_leave_one_out
    from deepmotion.pipeline.outputs import open_out_dir
    from deepmotion.pipeline.plan import check_leave_one_out
    from deepmotion.pipeline.reproduce import run_reproduce
    from deepmotion.pipeline.resume import saved_lines
    from deepmotion.report.html import REPORT_NAME

    protocol = _protocol_args(args)
    folders = [] if protocol == "cross_scene" else resolve_data(args.data)
    config = training_config(args, seed=args.seed)
    if args.networks is not None:
        config = dataclasses.replace(config, networks=tuple(args.networks))
    if args.crowd is not None:
        config = dataclasses.replace(config, crowds=tuple(args.crowd))
    if args.route:
        config = dataclasses.replace(config, route=True)
    if args.train_minutes is not None:
        if args.train_minutes < 0:
            raise DeepMotionError(f"--train-minutes must be >= 0, got {args.train_minutes}")
        config = dataclasses.replace(config, train_minutes=args.train_minutes or None)
    if protocol == "cross_scene":
        train_scenes, test_scenes = load_scenes(args.train_data), load_scenes(args.test_data)
        cross_scene_split(train_scenes, test_scenes)  # disjoint, with people: before --out
    else:
        scenes = load_scenes(folders)
        roles = SceneRoles.load(args.scenes).assign(scenes) if args.scenes else None
        if protocol == "roles":
            assert roles is not None
            cross_scene_split(  # disjoint, with people: before --out
                roles["train"], roles["test"], validation_scenes=roles["validation"]
            )
        elif protocol == "leave_one_out":
            # The folds: every scene, or with roles the test scenes beside fixed train and
            # validation scenes.
            fixed = {"train_scenes": [], "validation_scenes": [], "roles_file": None}
            fold_scenes = scenes
            if roles is not None:
                fold_scenes = roles["test"]
                fixed = {
                    "train_scenes": roles["train"],
                    "validation_scenes": roles["validation"],
                    "roles_file": str(args.scenes),
                }
            check_leave_one_out(  # before --out is made
                fold_scenes, fixed["train_scenes"], fixed["validation_scenes"]
            )
    if args.resume:
        check_resumable(args.out)
    executor = executor_of(args)
    start = time.perf_counter()
    progress = not args.no_progress
    runs = {"executor": executor, "resume": args.resume, "progress": progress}
    try:
        with executor, open_out_dir(args.out, overwrite=args.overwrite or args.resume) as out:
            if args.resume:
                print(f"resuming {out} from what it saved:")
                for line in saved_lines(training_folders(out)):
                    print(f"  {line}")
            if protocol == "cross_scene":
                data = {"train_data": list(args.train_data), "test_data": list(args.test_data)}
                results = run_cross_scene(
                    train_scenes, test_scenes, out, config, data_folders=data, **runs
                ).results
            elif protocol == "roles":
                assert roles is not None
                results = run_cross_scene(
                    roles["train"],
                    roles["test"],
                    out,
                    config,
                    validation_scenes=roles["validation"],
                    roles_file=str(args.scenes),
                    data_folders={"data": [str(f) for f in folders], "scenes": args.scenes},
                    **runs,
                ).results
            elif protocol == "leave_one_out":
                results = run_leave_one_out(
                    fold_scenes, out, config, data_folders=folders, **fixed, **runs
                )
            else:
                results = run_reproduce(scenes, out, config, data_folders=folders, **runs)
    except (KeyboardInterrupt, Terminated):
        report_saved("reproduce", training_folders(Path(args.out)), args)
        raise
    if protocol == "leave_one_out":
        for fold in results["config"]["protocol"]["folds"]:
            print(f"fold {fold['test_scenes'][0]} (trained on {', '.join(fold['train_scenes'])}):")
            print(format_table(load_results(out / fold["out"] / "results.json")) + "\n")
        print("mean over folds:")
    print(format_table(results))
    print(
        f"\ndone in {time.perf_counter() - start:.0f} s; results in {out}/results.md, "
        f"{out}/results.json, "
        + (
            f"each fold's run, figures and report.html in {out}/folds/SCENE/"
            if protocol == "leave_one_out"
            else f"figures in {out}/figures/; open {out}/{REPORT_NAME} in a browser"
        )
    )
    return 0


def training_folders(out: Path) -> dict[str, Path]:
    """Every training folder of a reproduce run in ``out`` ({shown name: folder})."""
    found = sorted(out.glob("runs/*")) + sorted(out.glob("folds/*/runs/*"))
    return {str(p.relative_to(out)): p for p in found if p.is_dir()}


def check_resumable(out_dir: str) -> None:
    """``--resume`` needs a reproduce run in ``out_dir`` that has saved some training."""
    out = Path(out_dir)
    if not out.is_dir() or not training_folders(out):
        raise DeepMotionError(
            "nothing to resume: no training was saved here (no runs/ folder); start the run "
            "without --resume (and with --overwrite if the folder holds other files)",
            file=out,
        )
