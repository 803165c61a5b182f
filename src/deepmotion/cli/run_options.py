"""Options shared by the long commands (``reproduce``, ``sweep``): where their tasks run
(``--jobs``, ``--ray-address``), ``--resume``, and what an interruption tells the user
(``--route`` is in :mod:`deepmotion.cli.sim_options`, shared with ``evaluate`` and ``render``)."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from deepmotion.pipeline.executor import Executor, available_cores, default_jobs, make_executor


def add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="independent trainings and evaluations run at once, one process each "
        f"(default: one per core, {default_jobs()} here, and never more; 1 runs them one after "
        "the other in this process). The numbers do not depend on it",
    )
    p.add_argument(
        "--ray-address",
        metavar="ADDRESS",
        help="run the same tasks on a Ray cluster instead ('auto', 'ray://HOST:10001'; needs "
        "pip install 'deepmotion[ray]' and an --out folder every node sees)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted run in --out: finished parts are kept, an interrupted "
        "training goes on from its last.pt",
    )


def executor_of(args: argparse.Namespace) -> Executor:
    return make_executor(capped_jobs(args.jobs, args.ray_address), args.ray_address)


def capped_jobs(jobs: int | None, ray_address: str | None) -> int | None:
    """``--jobs``, at most one process per core this process may use (said on stderr when it
    asked for more); a Ray cluster's (``--ray-address``) is left as given."""
    cores = available_cores()
    if ray_address or jobs is None or jobs <= cores:
        return jobs
    print(
        f"deepmotion: note: --jobs {jobs} is more than the {cores} core"
        f"{'s' if cores > 1 else ''} here; running {cores} at once",
        file=sys.stderr,
    )
    return cores


def continue_command(args: argparse.Namespace) -> str:
    """The command line that continues this one: the same arguments, ``--resume`` added and
    ``--overwrite`` left out."""
    argv = list(getattr(args, "argv", None) or sys.argv[1:])
    argv = [a for a in argv if a != "--overwrite"]
    if "--resume" not in argv:
        argv.append("--resume")
    return "deepmotion " + shlex.join(argv)


def report_saved(
    what: str, runs: dict[str, Path], args: argparse.Namespace, extra: list[str] = ()
) -> None:
    """Print (stderr) what an interrupted command saved and how to continue it."""
    from deepmotion.pipeline.resume import saved_lines  # torch: not at --help time

    lines = [*extra, *saved_lines(runs)]
    print(f"deepmotion: {what} interrupted; saved so far:", file=sys.stderr)
    for line in lines or ["nothing yet"]:
        print(f"  {line}", file=sys.stderr)
    print(f"continue with: {continue_command(args)}", file=sys.stderr)
