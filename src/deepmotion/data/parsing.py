"""Reading the text files of a scene: one strict number syntax, integer ids, bounds, and one
error line naming the file (and line) for anything else.

Shared by the EWAP layout (:mod:`deepmotion.data.ewap`), the four-column format
(:mod:`deepmotion.data.four_column`), the Stanford Drone Dataset (:mod:`deepmotion.data.sdd`)
and the Edinburgh tracks (:mod:`deepmotion.data.edinburgh`), so the same mistake gets the same
message in all.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from deepmotion.errors import DeepMotionError

# The number syntax of every text file of a scene: plain decimal or scientific notation
# (``12``, ``-0.5``, ``.5``, ``7.8000000e+02``); no underscores, hex, nan or inf, which
# Python's float() would accept. Numbers are separated by spaces, tabs or commas.
NUMBER_PATTERN = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
NUMBER_SYNTAX = "plain decimal or scientific notation such as -1.5 or 7.8e+02"
# Frame numbers and person ids are integers in [0, MAX_ID).
MAX_ID = 2**31
# Bounds on the positions and velocities a scene uses.
MAX_ABS_POSITION_M = 1e5
MAX_ABS_VELOCITY_MPS = 100.0


# What a path that exists but is neither a regular file nor a folder is told.
NOT_REGULAR = "exists but is not a regular file (a device, a FIFO or a socket, or a link to one)"


def check_is_file(path: Path, *, needed_by: str = "a scene folder in the EWAP layout") -> None:
    """An error unless ``path`` is a regular file (a folder, a device or FIFO, or nothing at
    all, is named)."""
    if path.is_dir():
        raise DeepMotionError("is a folder; expected a file of the EWAP layout here", file=path)
    if path.exists() and not path.is_file():
        raise DeepMotionError(f"{NOT_REGULAR}; expected a text file", file=path)
    if not path.is_file():
        raise DeepMotionError(f"file not found; {needed_by} needs it", file=path)


def cannot_read(path: Path, err: OSError) -> DeepMotionError:
    """The one-line error for a file the operating system refuses to read."""
    return DeepMotionError(
        f"cannot be read ({err.strerror or type(err).__name__}); expected a readable file",
        file=path,
    )


def read_lines(path: Path) -> list[str]:
    """The lines of a UTF-8 text file (LF, CRLF or CR endings; a leading byte-order mark is
    dropped), or a one-line error."""
    return read_text(path).splitlines()  # handles LF, CRLF and CR line endings


def read_text(path: Path) -> str:
    """The text of a UTF-8 text file (a leading byte-order mark dropped), or a one-line error."""
    check_is_file(path)
    try:
        return path.read_text(encoding="utf-8-sig", errors="strict")
    except UnicodeDecodeError as err:
        raise DeepMotionError(f"not a text file ({err.reason})", file=path) from None
    except OSError as err:  # permissions, I/O errors, a folder after all
        raise cannot_read(path, err) from None


def shown(line: str, limit: int = 80) -> str:
    """``line`` stripped, quoted, and cut to ``limit`` characters for an error message."""
    text = line.strip()
    return repr(text if len(text) <= limit else text[:limit] + "...")


def is_number(token: str) -> bool:
    """Whether ``token`` is a number in :data:`NUMBER_PATTERN`'s syntax."""
    return NUMBER_PATTERN.fullmatch(token) is not None


def parse_numbers(path: Path, lineno: int, line: str, expected: str) -> list[float]:
    """The numbers of one line, in the strict syntax of :data:`NUMBER_PATTERN`, all finite."""
    values = []
    for tok in line.replace(",", " ").split():
        if not is_number(tok):
            if tok.lower().lstrip("+-") in ("nan", "inf", "infinity"):
                raise DeepMotionError(
                    f"expected finite numbers ({expected}), got {shown(line)}",
                    file=path,
                    line=lineno,
                )
            raise DeepMotionError(
                f"expected {expected}, got {shown(line)} ({shown(tok, 20)} is not a number in "
                f"{NUMBER_SYNTAX}; no underscores, hex, nan or inf)",
                file=path,
                line=lineno,
            )
        value = float(tok)
        if not math.isfinite(value):  # e.g. 1e400
            raise DeepMotionError(
                f"expected finite numbers ({expected}), got {shown(line)}", file=path, line=lineno
            )
        values.append(value)
    return values


def check_id(value: float, what: str, path: Path, lineno: int) -> int:
    """``value`` as an integer id in [0, MAX_ID), or an error naming ``what``."""
    if not (value == int(value) and 0 <= value < MAX_ID):
        raise DeepMotionError(
            f"expected {what} to be an integer in [0, 2**31), got {value:g}", file=path, line=lineno
        )
    return int(value)


def check_bound(value: float, bound: float, what: str, unit: str, path: Path, lineno: int) -> None:
    """An error unless ``|value| <= bound`` (``what`` in ``unit``)."""
    if abs(value) > bound:
        raise DeepMotionError(
            f"{what} {value:g} {unit} is out of range; expected |{what}| <= {bound:g} {unit}",
            file=path,
            line=lineno,
        )


def frame_and_person(frame: float, person: float, path: Path, lineno: int) -> tuple[int, int]:
    """The (frame, person id) of a row as integers, each checked by :func:`check_id`."""
    return (
        check_id(frame, "the frame number", path, lineno),
        check_id(person, "the person id", path, lineno),
    )


def check_new_row(
    key: tuple[int, int], seen: dict[tuple[int, int], int], path: Path, lineno: int
) -> None:
    """Record ``key`` (frame, person) in ``seen`` (key -> line); a second row for the same
    frame and person is an error naming both lines."""
    if key in seen:
        raise DeepMotionError(
            f"duplicate row for frame {key[0]} and person {key[1]} (first at line {seen[key]}); "
            "expected one row per (frame, id)",
            file=path,
            line=lineno,
        )
    seen[key] = lineno


def sort_by_person(table: np.ndarray) -> np.ndarray:
    """The rows of ``table`` (column 0 the frame, column 1 the person id) sorted by person,
    then frame."""
    return table[np.lexsort((table[:, 0], table[:, 1]))]
