"""Entry point of the ``deepmotion`` command: one subcommand per pipeline stage.

Each subcommand lives in its own module with ``register(subparsers)``, which adds its parser and
sets ``func`` to a callable taking the parsed arguments and returning an exit code. A module
imports at its top only what its parser needs (argparse, the light modules of names and
defaults); its ``run`` functions import numpy, torch and the pipeline, so that ``--help``
starts at once. A command line naming a subcommand imports only that subcommand's module.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

from deepmotion import __version__
from deepmotion.errors import DeepMotionError, DeepMotionWarning

# Each subcommand and the module of deepmotion.cli that registers it, in the order --help
# lists them.
COMMAND_MODULES = {
    "data": "deepmotion.cli.data_cmd",
    "crowd": "deepmotion.cli.crowd_cmd",
    "bench": "deepmotion.cli.bench_cmd",
    "train": "deepmotion.cli.train_cmd",
    "evaluate": "deepmotion.cli.evaluate_cmd",
    "decide": "deepmotion.cli.decide_cmd",
    "reproduce": "deepmotion.cli.reproduce_cmd",
    "sweep": "deepmotion.cli.sweep_cmd",
    "demo": "deepmotion.cli.demo_cmd",
    "render": "deepmotion.cli.render_cmd",
    "export": "deepmotion.cli.export_cmd",
}

# The Gymnasium environment (deepmotion.envs.ENV_ID; a test checks they agree: importing
# deepmotion.envs here would import gymnasium and numpy, and fail without the gym extra).
GYM_EPILOG = """\
Gymnasium: the replay simulator is the environment 'deepmotion/CrowdReplay-v0' (pip install
'deepmotion[gym]'): import deepmotion.envs, then gymnasium.make("deepmotion/CrowdReplay-v0",
scene="path/to/seq_eth"), or gymnasium.make_vec(..., num_envs=N) for N episodes stepped
together; docs/using.md, section 2."""


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand; given ``argv`` whose first word is a subcommand, of
    that one alone (its module alone is imported; it parses ``argv`` as the whole would)."""
    parser = argparse.ArgumentParser(
        prog="deepmotion",
        description="Learn to navigate through crowds like people do (DeepMoTIon and baselines).",
        epilog=GYM_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"deepmotion {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    first = argv[0] if argv else None
    names = [first] if first in COMMAND_MODULES else list(COMMAND_MODULES)
    for name in names:
        importlib.import_module(COMMAND_MODULES[name]).register(sub)
    return parser


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every ``finally`` block runs (temporary
    files and work folders are removed) before the command exits. A BaseException, like
    KeyboardInterrupt, so that no ``except Exception`` handler swallows it."""


@contextmanager
def terminate_as_exception() -> Iterator[None]:
    """For the block, SIGTERM raises :class:`Terminated` (the previous handler is restored
    after it). Outside the main thread, where handlers cannot be set, nothing changes."""

    def handler(signum: int, frame: object) -> None:
        raise Terminated

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    """Print a warning as one line on stderr: ``deepmotion: warning: ...`` (ours as they are;
    any other with its type and origin), instead of Python's two-line format."""
    text = " ".join(str(message).split())
    if not issubclass(category, DeepMotionWarning):
        text = f"{category.__name__}: {text} ({Path(filename).name}:{lineno})"
    print(f"deepmotion: warning: {text}", file=file or sys.stderr)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    args.argv = argv  # for "continue with: ..."
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with warnings.catch_warnings(), terminate_as_exception():
            warnings.showwarning = show_warning
            return int(args.func(args) or 0)
    except DeepMotionError as err:
        print(f"deepmotion: error: {err}", file=sys.stderr)
        return 1
    except OSError as err:  # the file system failed under us (disk full, I/O error, ...)
        where = f"{err.filename}: " if err.filename else ""
        print(f"deepmotion: error: {where}{err.strerror or err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("deepmotion: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("deepmotion: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM


if __name__ == "__main__":
    # ``python -m deepmotion.cli.main``: run the package's copy of this module, whose
    # Terminated the subcommands catch (this one, ``__main__``, is a second copy).
    from deepmotion.cli import main as package_main

    sys.exit(package_main.main())
