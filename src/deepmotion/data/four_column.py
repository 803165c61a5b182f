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
    MAX_ID,
    check_bound,
    check_new_row,
    frame_and_person,
    is_number,
    parse_numbers,
    read_text,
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
    """:func:`read_four_column`'s table and the line (1-based) of each of its rows (N,).

    The file is read in blocks of lines: a block of plain rows (digits, signs, points,
    exponents, tabs, spaces, commas) by vectorised code (:func:`_plain_block`), any other one
    line by line; then every row's ids, bounds and duplicates are checked at once. The first
    bad line in the file is named with the message the line-by-line reading gives it.
    """
    text = read_text(path)
    if any(c in text for c in _OTHER_BREAKS):  # str.splitlines's breaks beyond LF, CR, CRLF
        return _read_line_by_line(path, text.splitlines())
    if "\r" in text:  # CR and CRLF line breaks: one LF each, the same line numbers
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    tables: list[np.ndarray] = []
    lines: list[np.ndarray] = []
    first_line = 1
    lo = 0
    while lo < len(text):
        hi = text.find("\n", lo + _BLOCK_CHARS)
        hi = len(text) if hi < 0 else hi + 1
        block = text[lo:hi]
        plain = _plain_block(block)
        if plain is None:
            rows: list[tuple[int, int, float, float]] = []
            row_lines: list[int] = []
            seen: dict[tuple[int, int], int] = {}
            try:
                for lineno, line in enumerate(block.split("\n"), start=first_line):
                    row = _check_row(path, lineno, line, seen)
                    if row is not None:
                        rows.append(row)
                        row_lines.append(lineno)
            except DeepMotionError:  # an earlier bad row (of an earlier block) comes first
                tables.append(np.array(rows, dtype=np.float64).reshape(-1, 4))
                lines.append(np.array(row_lines, dtype=np.int64))
                _raise_first_bad_row(path, text, np.concatenate(tables), np.concatenate(lines))
                raise
            tables.append(np.array(rows, dtype=np.float64).reshape(-1, 4))
            lines.append(np.array(row_lines, dtype=np.int64))
        else:
            tables.append(plain[0])
            lines.append(plain[1] + first_line)
        first_line += block.count("\n")
        lo = hi
    table = np.concatenate(tables) if tables else np.zeros((0, 4))
    row_lines = np.concatenate(lines) if lines else np.zeros(0, np.int64)
    del tables, lines
    if len(table) == 0:
        raise DeepMotionError(f"the file is empty; expected rows of '{FOUR_COLUMNS}'", file=path)
    order = _raise_first_bad_row(path, text, table, row_lines)
    del text  # (the memory of a big file's text, before the sorted copy)
    return table[order], row_lines[order]


def _check_row(
    path: Path, lineno: int, line: str, seen: dict[tuple[int, int], int]
) -> tuple[int, int, float, float] | None:
    """One line checked: its row ``frame, person, x, y``, None if it is blank, or the error."""
    if not line.strip():
        return None
    expected = f"4 numbers ({FOUR_COLUMNS})"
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
    return (key[0], key[1], values[2], values[3])


def _read_line_by_line(path: Path, lines: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Every line checked in turn (the reading of files with unusual line breaks)."""
    rows: list[tuple[int, int, float, float]] = []
    line_numbers: list[int] = []
    seen: dict[tuple[int, int], int] = {}
    for lineno, line in enumerate(lines, start=1):
        row = _check_row(path, lineno, line, seen)
        if row is not None:
            rows.append(row)
            line_numbers.append(lineno)
    if not rows:
        raise DeepMotionError(f"the file is empty; expected rows of '{FOUR_COLUMNS}'", file=path)
    return _sorted(np.array(rows, dtype=np.float64), np.asarray(line_numbers, dtype=np.int64))


def _sorted(table: np.ndarray, lines: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``table`` (rows ``frame, person, ...``) and ``lines`` sorted by person, then frame."""
    order = np.lexsort((table[:, 0], table[:, 1]))
    return table[order], lines[order]


# Line breaks of str.splitlines other than LF and CR (a file holding one is read line by line).
_OTHER_BREAKS = "\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"
# The bytes of a plain block (others are read line by line), and those of its numbers.
_PLAIN_BYTES = b"0123456789+-.eE \t,\n"
_NUMBER_BYTES = np.zeros(256, dtype=bool)
_NUMBER_BYTES[list(b"0123456789+-.eE")] = True
# Characters per block of lines (bounds the memory of the vectorised reading).
_BLOCK_CHARS = 1 << 20
# A plain decimal of at most this many digits is m / 10**d with m < 2**53 and d <= 22, which
# one IEEE division rounds correctly: Python's float() of it, without calling it per token.
_EXACT_DIGITS = 15
_POW10_INT = 10 ** np.arange(19, dtype=np.int64)
_POW10_FLOAT = 10.0 ** np.arange(_EXACT_DIGITS + 1)


def _plain_block(block: str) -> tuple[np.ndarray, np.ndarray] | None:
    """The rows (R, 4) of a block of plain lines (file order) and each row's line within the
    block (0-based), or None for a block to read line by line: other characters, a line of
    other than 0 or 4 numbers, a line of commas only, or a token that is no number (such as
    ``1e`` or ``1.2.3``). Over these characters Python's ``float`` accepts exactly the syntax
    of :data:`deepmotion.data.parsing.NUMBER_PATTERN`."""
    if not block.isascii():
        return None
    raw = block.encode("ascii")
    if raw.translate(None, _PLAIN_BYTES):
        return None
    data = np.frombuffer(raw, dtype=np.uint8)
    is_number = _NUMBER_BYTES[data]
    starts = np.flatnonzero(is_number & ~np.concatenate([[False], is_number[:-1]]))
    ends = np.flatnonzero(is_number & ~np.concatenate([is_number[1:], [False]])) + 1
    breaks = np.flatnonzero(data == ord("\n"))
    per_line = np.bincount(np.searchsorted(breaks, starts), minlength=len(breaks) + 1)
    if not np.isin(per_line, (0, 4)).all():
        return None
    commas = np.flatnonzero(data == ord(","))
    if len(commas) and (per_line[np.searchsorted(breaks, commas)] == 0).any():
        return None  # a line of commas (and blanks) is no blank line
    values = _token_values(block, data, starts, ends)
    if values is None:
        return None
    return values.reshape(-1, 4), np.flatnonzero(per_line == 4)


def _token_values(
    block: str, data: np.ndarray, starts: np.ndarray, ends: np.ndarray
) -> np.ndarray | None:
    """The values (T,) of the tokens ``data[starts[k]:ends[k]]`` (runs of number bytes), as
    Python's ``float`` gives them; None if one is not a number."""
    if len(starts) == 0:
        return np.zeros(0)
    is_digit = (data >= ord("0")) & (data <= ord("9"))
    is_dot = data == ord(".")

    def per_token(mask: np.ndarray) -> np.ndarray:  # each token's count of ``mask`` bytes
        return np.add.reduceat(mask, starts, dtype=np.int64)

    digits = per_token(is_digit)
    dots = per_token(is_dot)
    first = data[starts]
    signed = (first == ord("+")) | (first == ord("-"))
    # digits, at most one point and a leading sign, nothing else (no exponent)
    simple = (ends - starts - digits == signed + dots) & (dots <= 1)
    simple &= (digits >= 1) & (digits <= _EXACT_DIGITS)
    # each byte's token (bytes before the first token: -1; they are no digits)
    token_start = np.zeros(len(data), dtype=np.int64)
    token_start[starts] = 1
    token = np.cumsum(token_start) - 1
    digit_count = np.cumsum(is_digit, dtype=np.int64)
    last_digit_count = digit_count[ends - 1]  # of each token's last byte
    place = _POW10_INT[np.clip(last_digit_count[token] - digit_count, 0, len(_POW10_INT) - 1)]
    mantissa = np.add.reduceat(np.where(is_digit, (data - ord("0")) * place, 0), starts)
    decimals = np.zeros(len(starts), dtype=np.int64)
    points = np.flatnonzero(is_dot)
    decimals[token[points]] = last_digit_count[token[points]] - digit_count[points]
    decimals = np.clip(decimals, 0, _EXACT_DIGITS)  # (others are not simple)
    values = mantissa / _POW10_FLOAT[decimals]
    values = np.where(first == ord("-"), -values, values)
    for k in np.flatnonzero(~simple):  # exponents, long mantissas, and what is no number
        try:
            values[k] = float(block[starts[k] : ends[k]])
        except ValueError:
            return None
    return values


def _raise_first_bad_row(path: Path, text: str, table: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """The line-by-line error of the first row (in file order) of ``table`` (file order, from
    ``lines`` of ``text``) that is invalid (ids, bounds, finite, duplicates); if none, the
    order (N,) that sorts the rows by person, then frame."""
    bad, order = _first_bad_row(table)
    if bad is None:
        return order
    row, earlier = bad
    lineno = int(lines[row])
    seen = {}
    if earlier is not None:  # a duplicate of the row at line lines[earlier]
        seen[(int(table[row, 0]), int(table[row, 1]))] = int(lines[earlier])
    _check_row(path, lineno, _line_of(text, lineno), seen)  # raises
    raise AssertionError(f"line {lineno} should have been refused")  # pragma: no cover


def _first_bad_row(table: np.ndarray) -> tuple[tuple[int, int | None] | None, np.ndarray]:
    """The first row (in file order) of a table in file order that the line-by-line reading
    would refuse, and for a duplicate the row of its first occurrence (else None), or None if
    every row is valid; and the order that sorts the rows by person, then frame."""
    frame, person, x, y = table.T
    finite = np.isfinite(table).all(axis=1)
    ids_ok = (
        (frame == np.floor(frame))
        & (frame >= 0)
        & (frame < MAX_ID)
        & (person == np.floor(person))
        & (person >= 0)
        & (person < MAX_ID)
    )
    inside = (np.abs(x) <= MAX_ABS_POSITION_M) & (np.abs(y) <= MAX_ABS_POSITION_M)
    row_bad = ~(finite & ids_ok & inside)
    first = int(np.argmax(row_bad)) if row_bad.any() else len(table)
    order = np.lexsort((frame, person))  # stable: a key's rows in file order
    sorted_frame = frame[order]
    same = sorted_frame[1:] == sorted_frame[:-1]
    del sorted_frame
    sorted_person = person[order]
    same &= sorted_person[1:] == sorted_person[:-1]
    del sorted_person
    duplicate = np.zeros(len(table), dtype=bool)
    duplicate[order[1:][same]] = True
    if duplicate[:first].any():
        first = int(np.argmax(duplicate))
        earlier = np.flatnonzero(
            (frame[:first] == frame[first]) & (person[:first] == person[first])
        )
        return (first, int(earlier[0])), order
    return ((first, None) if first < len(table) else None), order


def _line_of(text: str, lineno: int) -> str:
    """Line ``lineno`` (1-based) of ``text`` (LF line breaks)."""
    lo = 0
    for _ in range(lineno - 1):
        lo = text.index("\n", lo) + 1
    hi = text.find("\n", lo)
    return text[lo : None if hi < 0 else hi]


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
