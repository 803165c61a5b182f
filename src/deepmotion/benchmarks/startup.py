"""Start-up time of the ``deepmotion`` command: wall seconds of fresh Python processes, each
running the command line as the console script does, until it exits."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from deepmotion.errors import DeepMotionError

# What the console script ``deepmotion`` runs (pyproject.toml's [project.scripts]); the same
# in every version of the package, so another source tree can be timed too (--src).
CONSOLE_SCRIPT = "import sys; from deepmotion.cli.main import main; sys.exit(main())"
# The command lines timed by default: the top-level help and a few subcommands' help.
DEFAULT_COMMANDS = (("--help",), ("export", "--help"), ("train", "--help"), ("data", "--help"))


def startup_environment(src: str | Path | None) -> dict[str, str]:
    """The environment of the timed processes: this one's, with ``src`` (a source tree's
    ``src`` folder) first on PYTHONPATH when given."""
    env = dict(os.environ)
    if src is not None:
        if not (Path(src) / "deepmotion" / "cli" / "main.py").is_file():
            raise DeepMotionError(
                "holds no deepmotion/cli/main.py; expected a src folder", file=src
            )
        env["PYTHONPATH"] = os.pathsep.join(
            p for p in (str(Path(src).resolve()), env.get("PYTHONPATH")) if p
        )
    return env


def time_command(argv: Sequence[str], env: dict[str, str], python: str = sys.executable) -> float:
    """Wall seconds of one fresh process running ``deepmotion ARGV``; a DeepMotionError if it
    fails (its stderr's last line said)."""
    start = time.perf_counter()
    done = subprocess.run(
        [python, "-c", CONSOLE_SCRIPT, *argv],
        env=env,
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
    )
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        raise DeepMotionError(
            f"'deepmotion {' '.join(argv)}' exited with {done.returncode} ({last})"
        )
    return seconds


def bench_startup(
    commands: Sequence[Sequence[str]] = DEFAULT_COMMANDS,
    *,
    runs: int = 10,
    src: str | Path | None = None,
    python: str = sys.executable,
) -> list[dict]:
    """Per command line, the median (and every) wall time of ``runs`` fresh processes. The
    command lines take turns, so that a change in the machine's load spreads over all."""
    if runs < 1:
        raise DeepMotionError(f"runs must be >= 1, got {runs}")
    env = startup_environment(src)
    times: list[list[float]] = [[] for _ in commands]
    for _ in range(runs):
        for i, argv in enumerate(commands):
            times[i].append(time_command(argv, env, python))
    return [
        {
            "benchmark": "startup",
            "command": " ".join(["deepmotion", *argv]),
            "runs": runs,
            "median_s": statistics.median(t),
            "min_s": min(t),
            "max_s": max(t),
            "times_s": t,
            "src": None if src is None else str(src),
        }
        for argv, t in zip(commands, times, strict=True)
    ]
