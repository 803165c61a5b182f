"""The Edinburgh Informatics Forum Pedestrian Database as it ships: one file per day.

``tracks.DAY.txt`` starts with ``% Total number of trajectories in file are N``, then holds,
per trajectory, two MATLAB-style lines::

    Properties.R1=[points start_time end_time size width height histogram...];
    TRACK.R1=[[x y t];[x y t];...];

``x, y``: the centre of the detected target in pixels of a 640 x 480 image, 24.7 mm per pixel;
``t``: the capture frame number (about 9 frames per second; the capture host's load makes the
rate vary). The whole file is one scene (a day; named ``edinburgh_DAY``, e.g.
``edinburgh_01Jul``). Every target is a pedestrian.

Conventions (chosen after reading both days, 1408 trajectories):

* **World frame.** ``x = 0.0247 * x_px``, ``y = -0.0247 * y_px``: image y points down and is
  flipped, so the frame is right-handed with y up and its origin at the image's top-left
  corner, as for SDD (:mod:`deepmotion.data.sdd`).
* **Time base.** ``t / 9`` seconds. The file has frame numbers only, no clock times, so the
  nominal rate is the only time base there is; the rate's variation is not recoverable and
  is left as the noise it is. Within a track the frame number steps by 1 between 97-98 % of
  consecutive detections, by 2 to 12 for the rest (missed detections).
* **Resampling.** Onto the 0.4 s grid (3.6 frames per step) by linear interpolation on the
  uneven frame numbers, never across a gap longer than 0.8 s (more than 7.2 frames: a track
  is cut there; :mod:`deepmotion.data.resample`). The scene's frame numbers are the grid
  steps ``k`` (time ``0.4 k`` s after capture frame 0; frame step 1).
* **The tracker's joins.** 105 tracks (92 on 1 July, 13 on 1 August) hold the same frame
  number twice, with a jump between the two detections (about 0.5 m): two targets joined by
  the tracker. Such a track is cut there into two pieces, as at a long gap. A frame number
  that decreases is an error.
* **Noise.** Positions are used as detected (no smoothing). A piece too short to hold a grid
  time (under 0.4 s) has no position and is dropped; ``deepmotion data check`` counts what
  is kept.

Every line is checked: a header that is not the first line, a line of neither kind, a
Properties line without its TRACK line (or the other way round), a TRACK that does not match
its Properties (points, start and end frame), pixels outside the 640 x 480 image, and a
trajectory count that is not the header's are each an error naming the file and line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deepmotion.data.parsing import MAX_ID, NUMBER_PATTERN, read_lines, shown
from deepmotion.errors import DeepMotionError

HEADER = "% Total number of trajectories"
FPS = 9.0
PIXEL_M = 0.0247
IMAGE_PX = (640, 480)  # width (x), height (y)
# How much of a file looks_like_edinburgh reads.
SNIFF_BYTES = 256

_NUM = NUMBER_PATTERN.pattern
_HEADER = re.compile(r"%\s*Total number of trajectories in file are\s+([0-9]+)\s*")
_PROPERTIES = re.compile(rf"Properties\.R([0-9]+)\s*=\s*\[\s*((?:{_NUM}\s+)*{_NUM})\s*\]\s*;")
_POINT = rf"\[\s*{_NUM}\s+{_NUM}\s+[0-9]+\s*\]"
_TRACK = re.compile(rf"TRACK\.R([0-9]+)\s*=\s*\[\s*({_POINT}(?:\s*;\s*{_POINT})*)\s*\]\s*;")
_TRACK_START = re.compile(r"TRACK\.R")
POINT_SYNTAX = "[x y t] points separated by ';' (x, y pixels, t an integer frame number)"


@dataclass(frozen=True)
class EdinburghTracks:
    """The trajectories of one file, sorted by id, then frame: ``ids``, ``frames`` (N,)
    and pixel positions ``xy_px`` (N, 2); ``joins`` repeated frame numbers, where a piece
    begins (row indices into the arrays)."""

    ids: np.ndarray
    frames: np.ndarray
    xy_px: np.ndarray
    joins: np.ndarray
    header_count: int


def looks_like_edinburgh(path: Path) -> bool:
    """Whether ``path`` starts with the Edinburgh header line."""
    try:
        with path.open("rb") as stream:
            head = stream.read(SNIFF_BYTES)
    except OSError:
        return False
    return head.decode("utf-8", errors="replace").lstrip().startswith(HEADER)


def scene_name(path: Path) -> str:
    """``edinburgh_01Jul`` for ``tracks.01Jul.txt`` (``edinburgh_STEM`` for another name)."""
    stem = path.stem
    return "edinburgh_" + (stem[len("tracks.") :] if stem.startswith("tracks.") else stem)


def read_tracks(path: Path) -> EdinburghTracks:
    """Parse and check a ``tracks.DAY.txt`` (module doc)."""
    lines = read_lines(path)
    count: int | None = None
    pending: tuple[int, int, np.ndarray] | None = None  # (line, id, properties)
    ids: list[np.ndarray] = []
    points: list[np.ndarray] = []
    seen: dict[int, int] = {}
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        if count is None:
            m = _HEADER.fullmatch(line)
            if m is None:
                raise DeepMotionError(
                    f"expected the header '{HEADER} in file are N' as the first line, got "
                    f"{shown(line)}",
                    file=path,
                    line=lineno,
                )
            count = int(m.group(1))
            continue
        if line.startswith("Properties"):
            if pending is not None:
                raise DeepMotionError(
                    f"Properties.R{pending[1]} (line {pending[0]}) has no TRACK.R{pending[1]} "
                    "line after it; expected a TRACK line after each Properties line",
                    file=path,
                    line=lineno,
                )
            m = _PROPERTIES.fullmatch(line)
            if m is None:
                raise DeepMotionError(
                    "expected 'Properties.RN=[numbers...];' (plain decimal numbers separated "
                    f"by spaces), got {shown(line)}",
                    file=path,
                    line=lineno,
                )
            values = np.array(m.group(2).split(), dtype=np.float64)
            if len(values) < 3:
                raise DeepMotionError(
                    "expected Properties to start with 'points start_time end_time', got "
                    f"{len(values)} number(s)",
                    file=path,
                    line=lineno,
                )
            pending = (lineno, int(m.group(1)), values)
            continue
        if _TRACK_START.match(line):
            m = _TRACK.fullmatch(line)
            if m is None:
                raise DeepMotionError(
                    f"expected 'TRACK.RN=[[x y t];[x y t];...];' ({POINT_SYNTAX}), got "
                    f"{shown(line)}",
                    file=path,
                    line=lineno,
                )
            tid = int(m.group(1))
            if pending is None or pending[1] != tid:
                before = "no Properties line" if pending is None else f"Properties.R{pending[1]}"
                raise DeepMotionError(
                    f"TRACK.R{tid} follows {before}; expected Properties.R{tid} on the line "
                    "before it",
                    file=path,
                    line=lineno,
                )
            if tid in seen:
                raise DeepMotionError(
                    f"TRACK.R{tid} appears twice (first at line {seen[tid]}); expected each "
                    "trajectory once",
                    file=path,
                    line=lineno,
                )
            if tid >= MAX_ID // 1000:
                raise DeepMotionError(
                    f"expected the trajectory number to be below {MAX_ID // 1000:,}, got {tid}",
                    file=path,
                    line=lineno,
                )
            seen[tid] = lineno
            body = m.group(2).replace("[", " ").replace("]", " ").replace(";", " ")
            xyt = np.fromstring(body, dtype=np.float64, sep=" ").reshape(-1, 3)
            _check_track(path, lineno, tid, xyt, pending[2])
            ids.append(np.full(len(xyt), tid, dtype=np.int64))
            points.append(xyt)
            pending = None
            continue
        raise DeepMotionError(
            "expected a 'Properties.RN=[...];' or a 'TRACK.RN=[[x y t];...];' line, got "
            f"{shown(line)}",
            file=path,
            line=lineno,
        )
    if count is None:
        raise DeepMotionError(
            f"the file is empty; expected the header '{HEADER} in file are N' and trajectories",
            file=path,
        )
    if pending is not None:
        raise DeepMotionError(
            f"Properties.R{pending[1]} has no TRACK.R{pending[1]} line after it; expected a "
            "TRACK line after each Properties line",
            file=path,
            line=pending[0],
        )
    if len(seen) != count:
        raise DeepMotionError(
            f"the header announces {count} trajectories, the file holds {len(seen)}; expected "
            "the header's count",
            file=path,
        )
    if not seen:
        raise DeepMotionError("the file holds no trajectories; expected at least one", file=path)
    all_ids = np.concatenate(ids)
    xyt = np.concatenate(points)
    order = np.argsort(all_ids, kind="stable")  # each track's rows stay in file order
    all_ids, xyt = all_ids[order], xyt[order]
    frames = xyt[:, 2].astype(np.int64)
    same = np.append(False, all_ids[1:] == all_ids[:-1])
    joins = np.flatnonzero(same & np.append(False, np.diff(frames) == 0))
    return EdinburghTracks(
        ids=all_ids, frames=frames, xy_px=xyt[:, :2], joins=joins, header_count=count
    )


def _check_track(path: Path, lineno: int, tid: int, xyt: np.ndarray, props: np.ndarray) -> None:
    """A TRACK's pixels inside the image, its frames never decreasing and below 2**31, and
    its points, start and end frame those of its Properties line."""
    width, height = IMAGE_PX
    x, y, t = xyt[:, 0], xyt[:, 1], xyt[:, 2]
    outside = (x < 0) | (x > width) | (y < 0) | (y > height)
    if outside.any():
        i = int(np.argmax(outside))
        raise DeepMotionError(
            f"TRACK.R{tid} point {i + 1} [{x[i]:g} {y[i]:g} {t[i]:g}] lies outside the "
            f"{width} x {height} image; expected 0 <= x <= {width} and 0 <= y <= {height} pixels",
            file=path,
            line=lineno,
        )
    if t.max() >= MAX_ID:
        raise DeepMotionError(
            f"TRACK.R{tid}: frame number {t.max():g} is out of range; expected frames below 2**31",
            file=path,
            line=lineno,
        )
    back = np.diff(t) < 0
    if back.any():
        i = int(np.argmax(back)) + 1
        raise DeepMotionError(
            f"TRACK.R{tid} point {i + 1}: frame {t[i]:g} comes after frame {t[i - 1]:g}; "
            "expected frame numbers that never decrease along a track",
            file=path,
            line=lineno,
        )
    stated = (props[0], props[1], props[2])
    actual = (len(t), t[0], t[-1])
    if stated != actual:
        raise DeepMotionError(
            f"TRACK.R{tid} has {actual[0]} points from frame {actual[1]:g} to {actual[2]:g}, "
            f"its Properties say {stated[0]:g} points from {stated[1]:g} to {stated[2]:g}; "
            "expected them to agree",
            file=path,
            line=lineno,
        )
