"""``deepmotion bench``: throughput and latency figures, printed and written as JSON."""

from __future__ import annotations

import argparse
import json
import shlex

from deepmotion.cli.sim_options import add_runtime_option
from deepmotion.data.paths import DATA_HELP, resolve_data
from deepmotion.errors import DeepMotionError
from deepmotion.io import output_file, write_json
from deepmotion.models.names import METHODS, PAPER_METHODS
from deepmotion.simulator.constants import CROWD_MODES, LIDAR_CASTERS, LIDAR_RANGE_M

# The run functions import the benchmarks and the scene loaders (numpy, torch) themselves:
# --help imports only this.


def register(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser("bench", help="measure simulator and network speed")
    bench_sub = bench.add_subparsers(dest="bench_command", metavar="WHAT", required=True)
    lidar = bench_sub.add_parser("lidar", help="LiDAR scans per second for a batch of robots")
    _add_data(lidar)
    lidar.add_argument(
        "--batch",
        type=int,
        default=256,
        help=f"robots scanned together (default 256, at most {MAX_BENCH_BATCH:,})",
    )
    _add_range(lidar)
    lidar.add_argument(
        "--repeats", type=int, default=7, help="timed runs; the median is reported (default 7)"
    )
    lidar.add_argument(
        "--caster",
        choices=(*LIDAR_CASTERS, "both"),
        default="both",
        help="how the static map is cast: exact (the default of the simulator), fast (a table "
        "built once per map) or both, timed alternately (default both)",
    )
    _add_out(lidar)
    lidar.set_defaults(func=run_lidar)
    crowd = bench_sub.add_parser(
        "crowd",
        help="episode-steps per second of a baseline with the replayed and the simulated crowds",
        description="Runs a non-learned method (default sfm) on the test people of the seeded "
        "split (or everyone, --split all) with the replayed people, the reactive crowd, the "
        "power-law crowd and (when pyrvo is installed) the ORCA crowd, alternating them --repeats times, and "
        "prints each one's median episode-steps per second and the ratios to replay.",
    )
    _add_data(crowd)
    crowd.add_argument(
        "--method",
        default="sfm",
        choices=("sfm", "dwa", "straight_line"),
        help="the baseline stepped in every crowd (default sfm)",
    )
    crowd.add_argument(
        "--split",
        choices=("test", "all"),
        default="test",
        help="test: the seeded split's test people; all: every usable person (default test)",
    )
    crowd.add_argument("--seed", type=int, default=0, help="split seed (default 0)")
    crowd.add_argument(
        "--repeats", type=int, default=3, help="timed runs of each mode, alternated (default 3)"
    )
    _add_out(crowd)
    crowd.set_defaults(func=run_crowd)
    detour = bench_sub.add_parser(
        "detour", help="the detour's time per robot-step (batch 1) on states of recorded people"
    )
    _add_data(detour)
    detour.add_argument(
        "--states", type=int, default=2000, help="states timed, one at a time (default 2000)"
    )
    detour.add_argument("--seed", type=int, default=0, help="which states (default 0)")
    detour.add_argument(
        "--checkpoint",
        help="a deepmotion_plus best.pt: also time its whole policy step at batch 1 on the same "
        "states, with the detour and without",
    )
    _add_out(detour)
    detour.set_defaults(func=run_detour)
    nets = bench_sub.add_parser(
        "networks", help="policy-step latency (batch 1) and throughput (batch 256) of each network"
    )
    nets.add_argument(
        "--methods",
        nargs="+",
        choices=METHODS,
        default=None,
        metavar="KEY",
        help=f"the networks to time, with fresh weights (default all: {', '.join(METHODS)}; "
        "none with --checkpoint unless given)",
    )
    nets.add_argument(
        "--checkpoint",
        nargs="+",
        default=[],
        metavar="PATH",
        help="also time these trained networks (best.pt files), as a robot would run them",
    )
    nets.add_argument(
        "--repeats", type=int, default=7, help="timed runs; the median is reported (default 7)"
    )
    nets.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    add_runtime_option(nets)
    nets.add_argument(
        "--steps", type=int, default=200, help="policy steps per timed run at batch 1"
    )
    _add_out(nets)
    nets.set_defaults(func=run_networks)
    training = bench_sub.add_parser(
        "training",
        help="seconds of one training epoch (train pass, precise batch norm, evaluation)",
    )
    _add_data(training)
    training.add_argument(
        "--methods",
        nargs="+",
        choices=PAPER_METHODS,
        default=["deepmotion_lstm"],
        help="the paper's networks to time (default deepmotion_lstm)",
    )
    training.add_argument(
        "--repeats", type=int, default=3, help="fresh timed epochs; medians reported (default 3)"
    )
    training.add_argument(
        "--seed", type=int, default=0, help="split, initialisation and order seed"
    )
    training.add_argument(
        "--max-people", type=int, default=None, help="use at most this many training people"
    )
    training.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    _add_out(training)
    training.set_defaults(func=run_training)
    env = bench_sub.add_parser(
        "env",
        help="env-steps per second of the Gymnasium vector env against single envs",
        description="Steps CrowdReplayVectorEnv of N slots (LiDAR on, every robot walking at "
        "its goal, autoresets included) with the replayed and the reactive crowd, and "
        "CrowdReplayEnv one env at a time with the same policy; prints each one's median "
        "env-steps per second and the ratio (the first scene of --data).",
    )
    _add_data(env)
    env.add_argument(
        "--num-envs",
        type=int,
        nargs="+",
        default=[1, 64, 256, 1024],
        metavar="N",
        help="vector env sizes (default 1 64 256 1024)",
    )
    env.add_argument(
        "--crowd",
        nargs="+",
        choices=CROWD_MODES,
        default=["replay", "reactive"],
        help=f"crowd modes, of {' '.join(CROWD_MODES)} (default replay reactive)",
    )
    env.add_argument("--steps", type=int, default=10, help="steps per timed window (default 10)")
    env.add_argument(
        "--warmup-steps",
        type=int,
        default=30,
        help="untimed steps first, so that episodes end and restart (default 30)",
    )
    env.add_argument(
        "--repeats", type=int, default=3, help="timed runs; the median is reported (default 3)"
    )
    env.add_argument(
        "--single-envs",
        type=int,
        default=64,
        help="single envs taking turns for the baseline (default 64; its rate per env-step "
        "does not depend on how many)",
    )
    env.add_argument(
        "--caster",
        choices=LIDAR_CASTERS,
        default=LIDAR_CASTERS[0],
        help="how the envs' LiDAR casts the static map: exact (the default) or fast (the "
        "make_vec / env option lidar_caster='fast')",
    )
    _add_range(env)
    _add_out(env)
    env.set_defaults(func=run_env)
    startup = bench_sub.add_parser(
        "startup",
        help="seconds from a fresh process to the end of 'deepmotion --help' and other commands",
        description="Runs each command line --runs times in fresh Python processes (as the "
        "console script does, the command lines taking turns) and prints each one's median "
        "wall time.",
    )
    startup.add_argument(
        "--command",
        action="append",
        metavar="ARGS",
        help="a command line to time, without 'deepmotion' (e.g. 'export --help'); repeat for "
        "several (default: '--help', 'export --help', 'train --help', 'data --help')",
    )
    startup.add_argument(
        "--runs", type=int, default=10, help="fresh processes per command (default 10)"
    )
    startup.add_argument(
        "--src",
        metavar="FOLDER",
        help="time the package of this src folder (another checkout's) instead of this one",
    )
    _add_out(startup)
    startup.set_defaults(func=run_startup)


# The most robots ``bench lidar`` scans at once (256 by default; about 3 KB each, and more
# for the discs near them).
MAX_BENCH_BATCH = 65_536


def _add_data(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", nargs="*", help=DATA_HELP)


def _add_range(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--range-m",
        type=float,
        default=LIDAR_RANGE_M,
        help=f"LiDAR range in metres (default {LIDAR_RANGE_M:g})",
    )


def _add_out(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", help="write the results to this JSON file (a new file)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")


def _at_least_one(args: argparse.Namespace, *names: str) -> None:
    for name in names:
        value = getattr(args, name)
        if value < 1:
            raise DeepMotionError(f"--{name} must be >= 1, got {value}")


def _check_out(args: argparse.Namespace) -> None:
    """The --out JSON file's location, checked before the benchmark: an existing file is
    refused unless --overwrite."""
    with output_file(args.out, overwrite=args.overwrite, what="--out"):
        pass


def run_networks(args: argparse.Namespace) -> int:
    _at_least_one(args, "repeats", "threads", "steps")
    if args.out:
        _check_out(args)
    from deepmotion.benchmarks.networks import bench_networks

    methods = args.methods if args.methods is not None else [] if args.checkpoint else METHODS
    results = bench_networks(
        tuple(methods),
        repeats=args.repeats,
        threads=args.threads,
        steps_per_run=args.steps,
        checkpoints=tuple(args.checkpoint),
        runtime=args.runtime,
    )
    for r in results:
        name = r["method"] + (" (trained)" if "checkpoint" in r else "")
        print(
            f"{name:<26} {r['parameters']:>10,} params  {r['multiply_adds_per_step'] / 1e6:6.2f} M MACs  "
            f"policy step {1e3 * r['policy_latency_s']:6.3f} ms median, {1e3 * r['policy_cpu_s_per_step']:6.3f} ms CPU "
            f"(plain PyTorch {1e3 * r['plain_latency_s']:6.3f} ms) "
            f"at batch {r['small_batch']}  {r['throughput_steps_per_s']:>8.0f} steps/s at batch "
            f"{r['large_batch']}  ({r['threads']} thread(s), median of {r['repeats']}, "
            f"runtime {r['runtime']})"
        )
        if "detour_policy_latency_s" in r:
            print(
                f"{'':<26} with its detour round walls: policy step "
                f"{1e3 * r['detour_policy_latency_s']:6.3f} ms median, "
                f"{1e3 * r['detour_policy_cpu_s_per_step']:6.3f} ms CPU (random scans: the wall "
                "search runs at every step; recorded states: bench detour --checkpoint)"
            )
    if args.out:
        write_json(args.out, {"networks": results})
    print(
        json.dumps(
            {
                r.get("checkpoint", r["method"]): round(1e3 * r["policy_latency_s"], 3)
                for r in results
            }
        )
    )
    return 0


def run_detour(args: argparse.Namespace) -> int:
    _at_least_one(args, "states")
    if args.out:
        _check_out(args)
    from deepmotion.benchmarks.detour import bench_detour
    from deepmotion.data.scene import load_scenes

    results = [
        bench_detour(scene, n_states=args.states, seed=args.seed, checkpoint=args.checkpoint)
        for scene in load_scenes(resolve_data(args.data))
    ]
    for r in results:
        blocked = r["blocked_median_s"]
        print(
            f"{r['scene']}: {r['states']} states, median {1e3 * r['median_s']:.3f} ms per "
            f"robot-step; {100 * r['blocked_share']:.1f} % blocked by a wall, those "
            + (f"{1e3 * blocked:.1f} ms" if blocked is not None else "none")
        )
        if "policy_step_s" in r:
            print(
                f"  {args.checkpoint}: policy step {1e3 * r['policy_step_s']:.3f} ms with the "
                f"detour, {1e3 * r['network_step_s']:.3f} ms without (medians, batch 1)"
            )
    if args.out:
        write_json(args.out, {"detour": results})
    return 0


def run_crowd(args: argparse.Namespace) -> int:
    _at_least_one(args, "repeats")
    if args.out:
        _check_out(args)
    from deepmotion.benchmarks.crowd import bench_crowd
    from deepmotion.data.scene import load_scenes, pooled_mean_speed_mps
    from deepmotion.data.split import split_people

    scenes = load_scenes(resolve_data(args.data))
    split = split_people(scenes, seed=args.seed)
    if args.split == "all":
        people = {s.name: s.usable_people for s in scenes}
        train = [(s.name, p) for s in scenes for p in s.usable_people]
    else:
        people = {s.name: split.people("test", s.name) for s in scenes}
        train = list(split.train)
    speed = pooled_mean_speed_mps(scenes, train)
    r = bench_crowd(scenes, people, method=args.method, train_speed_mps=speed, repeats=args.repeats)
    for mode in r["modes"]:
        m = r[mode]
        print(
            f"{args.method} {mode:<8} {r['episodes']} episodes, {m['episode_steps']} episode-steps "
            f"in {m['median_s']:.2f} s: {m['episode_steps_per_s']:>8.0f} episode-steps/s "
            f"(median of {r['repeats']})"
        )
    for mode, ratio in r["slowdowns"].items():
        print(f"{mode} is {ratio:.2f} x slower than replay")
    if args.out:
        write_json(args.out, {"crowd": r})
    return 0


def run_lidar(args: argparse.Namespace) -> int:
    _at_least_one(args, "batch", "repeats")
    if args.batch > MAX_BENCH_BATCH:
        raise DeepMotionError(
            f"--batch {args.batch:,} robots is more than this benchmark scans at once; expected "
            f"at most {MAX_BENCH_BATCH:,} (each robot's scan and people take kilobytes)"
        )
    if args.out:
        _check_out(args)
    from deepmotion.benchmarks.lidar import bench_lidar
    from deepmotion.data.scene import load_scenes

    casters = LIDAR_CASTERS if args.caster == "both" else (args.caster,)
    results = []
    for scene in load_scenes(resolve_data(args.data)):
        r = bench_lidar(
            scene, batch=args.batch, range_m=args.range_m, repeats=args.repeats, casters=casters
        )
        for caster, c in r["casters"].items():
            print(
                f"{r['scene']:<16} {caster:<5} batch {r['batch']:>4}  range "
                f"{r['range_m']:>4.0f} m  {c['scans_per_s']:>9.0f} scans/s  (median of "
                f"{r['repeats']}, {r['wall_discs']} wall discs)"
            )
        if "fast" in r["casters"]:
            _print_fast(r)
        results.append(r)
    if args.out:
        write_json(args.out, {"lidar": results})
    per_scene = {
        r["scene"]: {c: round(v["scans_per_s"]) for c, v in r["casters"].items()} for r in results
    }
    print(json.dumps({"scans_per_s": per_scene}))
    return 0


def _print_fast(r: dict) -> None:
    """The fast caster's table, its distance from the exact scans and its speed-up."""
    fast = r["casters"]["fast"]
    line = (
        f"{r['scene']:<16} fast table: {fast['table_mb']:.1f} MB, built in "
        f"{fast['table_build_s']:.2f} s"
    )
    if "exact" in r["casters"]:
        ratio = fast["scans_per_s"] / r["casters"]["exact"]["scans_per_s"]
        line += (
            f"; {ratio:.1f} x the exact caster; {100 * fast['within_1cm']:.2f} % of beams "
            f"within 1 cm of it (99th percentile {100 * fast['p99_error_m']:.2f} cm, "
            f"largest {fast['max_error_m']:.2f} m)"
        )
    print(line)


def run_training(args: argparse.Namespace) -> int:
    _at_least_one(args, "repeats", "threads")
    if args.max_people is not None and args.max_people < 2:
        raise DeepMotionError(f"--max-people must be >= 2, got {args.max_people}")
    if args.out:
        _check_out(args)
    from deepmotion.benchmarks.training import bench_training
    from deepmotion.data.scene import load_scenes

    scenes = load_scenes(resolve_data(args.data))
    results = []
    for method in args.methods:
        r = bench_training(
            scenes,
            method=method,
            repeats=args.repeats,
            seed=args.seed,
            max_people=args.max_people,
            threads=args.threads,
        )
        parts, m = r["parts_s"], r["metrics"]
        print(
            f"{method:<16} epoch {r['epoch_s']:7.2f} s  (train {parts['train']:.2f} s, precise BN "
            f"{parts['precise_batch_norm']:.2f} s, evaluation {parts['evaluation']:.2f} s; CPU "
            f"{r['epoch_cpu_s']:.2f} s; {r['minor_page_faults']:,} minor page faults)  "
            f"{r['samples']['train_steps']} training steps, median of {r['repeats']}, "
            f"{r['threads']} thread(s); train loss {m['train_loss']:.4f}, test acc(+/-10 deg) "
            f"{100 * m['test_direction_acc_10deg']:.1f} %"
        )
        results.append(r)
    if args.out:
        write_json(args.out, {"training": results})
    print(json.dumps({"epoch_s": {r["method"]: round(r["epoch_s"], 3) for r in results}}))
    return 0


def run_startup(args: argparse.Namespace) -> int:
    _at_least_one(args, "runs")
    if args.out:
        _check_out(args)
    from deepmotion.benchmarks.startup import DEFAULT_COMMANDS, bench_startup

    commands = [shlex.split(c) for c in args.command] if args.command else DEFAULT_COMMANDS
    results = bench_startup(commands, runs=args.runs, src=args.src)
    for r in results:
        print(
            f"{r['command']:<28} median {r['median_s']:6.3f} s  (min {r['min_s']:.3f}, max "
            f"{r['max_s']:.3f}; {r['runs']} fresh processes)"
        )
    if args.out:
        write_json(args.out, {"startup": results})
    print(
        json.dumps({"startup_median_s": {r["command"]: round(r["median_s"], 3) for r in results}})
    )
    return 0


def run_env(args: argparse.Namespace) -> int:
    _at_least_one(args, "steps", "repeats", "single_envs")
    if args.warmup_steps < 0:
        raise DeepMotionError(f"--warmup-steps must be >= 0, got {args.warmup_steps}")
    bad = [n for n in args.num_envs if n < 1 or n > MAX_BENCH_BATCH]
    if bad:
        raise DeepMotionError(f"--num-envs must be in 1..{MAX_BENCH_BATCH:,}, got {bad}")
    if args.out:
        _check_out(args)
    from deepmotion.benchmarks.vector_env import bench_vector_env
    from deepmotion.data.scene import load_scenes
    from deepmotion.simulator.config import SimConfig

    scene = load_scenes(resolve_data(args.data))[0]

    def show(row: dict) -> None:
        print(
            f"{scene.name} {row['crowd']:<8} vector N={row['num_envs']:<5} "
            f"{row['env_steps_per_s']:>8.0f} env-steps/s, {row['env_steps_per_cpu_s']:>8.0f} per "
            f"CPU s (build {row['build_s']:.2f} s, {row['cohorts_at_end']} cohorts)",
            flush=True,
        )

    r = bench_vector_env(
        scene,
        sizes=args.num_envs,
        crowds=args.crowd,
        steps=args.steps,
        repeats=args.repeats,
        single_envs=args.single_envs,
        warmup_steps=args.warmup_steps,
        sim=SimConfig(lidar_range_m=args.range_m),
        lidar_caster=args.caster,
        on_row=show,
    )
    print(
        f"medians of {r['repeats']} runs of {r['steps']} steps; single env: "
        f"{args.single_envs} envs taking turns; LiDAR caster {r['lidar_caster']}"
    )
    for crowd, m in r["modes"].items():
        print(
            f"{r['scene']} {crowd:<8} single env {m['single_env_steps_per_s']:>8.0f} env-steps/s, "
            f"{m['single_env_steps_per_cpu_s']:>8.0f} per CPU s"
        )
        for row in m["vector"]:
            print(
                f"{r['scene']} {crowd:<8} vector N={row['num_envs']:<5} "
                f"x{row['ratio_to_single']:.2f} the single env (wall), "
                f"x{row['cpu_ratio_to_single']:.2f} (CPU)"
            )
    if args.out:
        write_json(args.out, {"env": r})
    return 0
