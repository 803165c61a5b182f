"""Entry point of the ``deepmotion`` command: one subcommand per pipeline stage.

Each subcommand lives in its own module with ``register(subparsers)``, which adds its parser and
sets ``func`` to a callable taking the parsed arguments and returning an exit code.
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

# Modules of deepmotion.cli that register subcommands, in the order --help lists them.
COMMAND_MODULES = (
    "deepmotion.cli.data_cmd",
    "deepmotion.cli.crowd_cmd",
    "deepmotion.cli.bench_cmd",
    "deepmotion.cli.train_cmd",
    "deepmotion.cli.evaluate_cmd",
    "deepmotion.cli.reproduce_cmd",
    "deepmotion.cli.sweep_cmd",
    "deepmotion.cli.demo_cmd",
    "deepmotion.cli.render_cmd",
    "deepmotion.cli.export_cmd",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="deepmotion",
        description="Learn to navigate through crowds like people do (DeepMoTIon and baselines).",
    )
    parser.add_argument("--version", action="version", version=f"deepmotion {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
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
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for "continue with: ..."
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
