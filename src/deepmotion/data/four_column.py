"""The four-column text format of ETH/UCY that most trajectory-prediction code ships
(Social-GAN, Trajectron++ and others): one file per scene, one line per annotation.

Each line is ``frame person x y``: the dataset frame number, the person id (both integers,
possibly written as floats such as ``10.0``), and the position in metres; numbers separated by
tabs or spaces (or commas), in the strict syntax of :mod:`deepmotion.data.parsing`. Blank lines
are skipped. Annotations come every ``k`` frames (the frame step, inferred from the tracks as
for EWAP) at 2.5 Hz. The format has no velocities: they are taken from the positions
(:func:`velocities_from_positions`), and no obstacle map: such a scene has no static obstacles.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deepmotion.data.parsing import (
    MAX_ABS_POSITION_M,
    MAX_ABS_VELOCITY_MPS,
    check_bound,
    check_new_row,
    frame_and_person,
    is_number,
    parse_numbers,
    read_lines,
)
from deepmotion.errors import DeepMotionError

FOUR_COLUMNS = "frame person x y"
# How much of a file :func:`looks_like_four_column` reads to find its first line.
SNIFF_BYTES = 4096
# Tokens that are no numbers in our syntax but show a row of numbers (refused when loaded).
NOT_FINITE = ("nan", "inf", "infinity")


def read_four_column(path: Path) -> np.ndarray:
    """Parse a four-column file, checking every row: a table (N, 4) of ``frame, person id,
    x, y`` (metres) sorted by person, then frame."""
    return read_four_column_lines(path)[0]


def read_four_column_lines(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """:func:`read_four_column`'s table and the line (1-based) of each of its rows (N,)."""
    rows: list[tuple[int, int, float, float]] = []
    line_numbers: list[int] = []
    seen: dict[tuple[int, int], int] = {}
    expected = f"4 numbers ({FOUR_COLUMNS})"
    for lineno, line in enumerate(read_lines(path), start=1):
        if not line.strip():
            continue
        values = parse_numbers(path, lineno, line, expected)
        if len(values) != 4:
            hint = "; is this an obsmat.txt? load its folder" if len(values) == 8 else ""
            raise DeepMotionError(
                f"expected {expected}, got {len(values)}{hint}", file=path, line=lineno
            )
        key = frame_and_person(values[0], values[1], path, lineno)
        check_bound(values[2], MAX_ABS_POSITION_M, "x", "m", path, lineno)
        check_bound(values[3], MAX_ABS_POSITION_M, "y", "m", path, lineno)
        check_new_row(key, seen, path, lineno)
        rows.append((key[0], key[1], values[2], values[3]))
        line_numbers.append(lineno)
    if not rows:
        raise DeepMotionError(f"the file is empty; expected rows of '{FOUR_COLUMNS}'", file=path)
    table = np.array(rows, dtype=np.float64)
    order = np.lexsort((table[:, 0], table[:, 1]))
    return table[order], np.asarray(line_numbers, dtype=np.int64)[order]


def check_velocities(
    path: Path, table: np.ndarray, velocity_mps: np.ndarray, lines: np.ndarray
) -> None:
    """The rule of every scene's velocities (obsmat's, :data:`MAX_ABS_VELOCITY_MPS` on each
    component) for the velocities (N, 2) taken from the positions of ``table`` (rows sorted
    by person, then frame, read from ``lines``): an error naming the first line (in the file)
    whose velocity breaks it, and the two lines it was taken from."""
    bad = np.abs(velocity_mps) > MAX_ABS_VELOCITY_MPS
    rows = np.nonzero(bad.any(axis=1))[0]
    if len(rows) == 0:
        return
    i = int(rows[np.argmin(lines[rows])])
    axis = 0 if bad[i, 0] else 1
    what = ("v_x", "v_y")[axis]
    person = table[i, 1]
    before = i - 1 if i > 0 and table[i - 1, 1] == person else i
    after = i + 1 if i + 1 < len(table) and table[i + 1, 1] == person else i
    raise DeepMotionError(
        f"{what} {velocity_mps[i, axis]:g} m/s of person {int(person)} at frame {int(table[i, 0])}, "
        f"taken from its positions at lines {lines[before]} and {lines[after]}, is out of range; "
        f"expected |{what}| <= {MAX_ABS_VELOCITY_MPS:g} m/s (the bound on obsmat velocities): "
        "is a position or a frame number mistyped?",
        file=path,
        line=int(lines[i]),
    )


def velocities_from_positions(
    frames: np.ndarray, xy_m: np.ndarray, frame_dt_s: float
) -> np.ndarray:
    """Velocities (T, 2) in m/s of one track from its frame numbers (T,) and positions (T, 2)
    in metres; ``frame_dt_s`` is the time between two consecutive dataset frames (s).

    Central differences inside the track (``(x[i+1] - x[i-1]) / (t[i+1] - t[i-1])``, the
    convention of the ETH obsmat files), one-sided ones at its two ends; a track of a single
    position stands still (0).
    """
    xy_m = np.asarray(xy_m, dtype=np.float64)
    t_s = np.asarray(frames, dtype=np.float64) * frame_dt_s
    velocity = np.zeros_like(xy_m)
    if len(t_s) < 2:
        return velocity
    velocity[0] = (xy_m[1] - xy_m[0]) / (t_s[1] - t_s[0])
    velocity[-1] = (xy_m[-1] - xy_m[-2]) / (t_s[-1] - t_s[-2])
    if len(t_s) > 2:
        velocity[1:-1] = (xy_m[2:] - xy_m[:-2]) / (t_s[2:] - t_s[:-2])[:, None]
    return velocity


def looks_like_four_column(path: Path) -> bool:
    """Whether ``path`` (a ``.txt`` file found in a data folder) is a scene: its first
    non-blank line is a row of numbers (after a UTF-8 byte-order mark, if any). A README or notes file is not; a file whose first row
    is numbers but not four of them is, so that loading it reports what is wrong."""
    try:
        with path.open("rb") as stream:
            head = stream.read(SNIFF_BYTES)
    except OSError:
        return True  # let the loader name the file and the reason
    text = head.decode("utf-8-sig", errors="replace")  # a leading byte-order mark is dropped
    for line in text.splitlines():
        tokens = line.replace(",", " ").split()
        if tokens:
            return all(is_number(tok) or tok.lower().lstrip("+-") in NOT_FINITE for tok in tokens)
    return False
