"""The Stanford Drone Dataset (SDD) as it ships: one folder per video, ``SCENE/videoN/``.

``annotations.txt`` holds one line per object and video frame (30 fps), separated by spaces::

    track_id xmin ymin xmax ymax frame lost occluded generated "label"

in pixels of the video frame (x right, y down). The dataset root, two levels above the video
folder, holds ``estimated_scales.yaml`` with the metres per pixel of every video
(``SCENE:`` / ``  videoN:`` / ``    scale: 0.0397``), read by a strict parser of that shape
(:func:`read_scales`).

Conventions:

* **World frame.** An object's position is the centre of its box, ``(cx, cy)`` pixels, times
  the video's scale ``s``: ``x = s * cx``, ``y = -s * cy``. The image's y points down, so it is
  flipped: the world frame is right-handed with y up (seen from above, angles counter-clockwise
  from +x as in the simulator), its origin at the image's top-left corner.
* **Rows.** ``lost=1`` rows (the object is out of view) have no position and are dropped.
  ``generated=1`` rows (the annotation tool's interpolation between the annotators' keyframes:
  97-99 % of SDD's rows) are kept, as is normal practice; dropping them would leave the
  keyframes only. ``occluded=1`` rows (hidden from the drone's camera, e.g. under a tree, but
  still annotated) are kept too: the object is there for a robot on the ground.
* **Time.** Frame ``f`` is at ``f / 30`` s. Tracks are resampled onto the 0.4 s grid
  (:mod:`deepmotion.data.resample`: linear inside a track, cut at gaps longer than 0.8 s, which
  in SDD come from lost rows); a scene's frame numbers are the video frames of the grid,
  multiples of 12 (frame step 12).
* **Labels.** ``"Pedestrian"`` is a pedestrian (replaced and imitated); ``"Biker"``,
  ``"Skater"``, ``"Cart"``, ``"Car"`` and ``"Bus"`` are other agents (moving obstacles). Any
  other label is an error naming the file and line; so is a track whose label changes.
* **Scene name.** ``SCENE_videoN`` (e.g. ``gates_video2``), unique across the dataset.

Parsing is vectorised (one regular expression checks every line, numpy reads the numbers);
the first bad line is then named with what was expected.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deepmotion.data.kinds import PEDESTRIAN
from deepmotion.data.parsing import NUMBER_PATTERN, read_lines, read_text, shown
from deepmotion.errors import DeepMotionError

ANNOTATIONS = "annotations.txt"
SCALES = "estimated_scales.yaml"
SDD_COLUMNS = 'track_id xmin ymin xmax ymax frame lost occluded generated "label"'
FPS = 30.0
# SDD's labels and the agent kinds they map to.
LABELS = {
    "Pedestrian": PEDESTRIAN,
    "Biker": "biker",
    "Skater": "skater",
    "Cart": "cart",
    "Car": "car",
    "Bus": "bus",
}
# Pixel coordinates are integers in [0, MAX_PIXEL] (SDD's frames are at most about 2000 wide).
MAX_PIXEL = 10_000
# Track ids below this bound (so that piece ids, id * 1000 + piece, stay below 2**31).
MAX_TRACK_ID = 2_000_000
# A metres-per-pixel scale in (0, MAX_SCALE_M] (SDD's are about 0.02 to 0.05).
MAX_SCALE_M = 1.0

_SEP = r"[ \t]+"
_INT = r"[0-9]{1,9}"
_LABEL = "|".join(LABELS)
_GOOD_LINE = r"[ \t]*" + _SEP.join([_INT] * 6 + ["[01]"] * 3 + [f'"(?:{_LABEL})"'])
# The first line that is neither blank nor a valid row.
_BAD_LINE = re.compile(rf"^(?!(?:{_GOOD_LINE})?[ \t]*$).*$", re.M)
_COLUMN_NAMES = SDD_COLUMNS.replace('"', "").split()


@dataclass(frozen=True)
class SddRows:
    """The valid rows of one annotations file (lost rows dropped), sorted by track, then
    frame: ``ids``, ``frames`` (N,), box centres ``centre_px`` (N, 2), and each track's kind."""

    ids: np.ndarray
    frames: np.ndarray
    centre_px: np.ndarray
    kinds: dict[int, str]


def is_sdd_video(folder: Path) -> bool:
    return (folder / ANNOTATIONS).is_file()


def is_sdd_scene(folder: Path) -> bool:
    """Whether ``folder`` is an SDD scene folder (``gates/``): it holds video folders."""
    try:
        return any(is_sdd_video(child) for child in folder.iterdir() if child.is_dir())
    except OSError:
        return False


def scene_name(video: Path) -> str:
    video = video.resolve()
    return f"{video.parent.name}_{video.name}"


def read_annotations(path: Path) -> SddRows:
    """Parse and check an ``annotations.txt`` (module doc); every bad line is an error
    naming the file, the line and what was expected."""
    text = read_text(path)
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    bad = _BAD_LINE.search(text)
    if bad is not None:
        lineno = text.count("\n", 0, bad.start()) + 1
        _diagnose(path, lineno, bad.group(0))
    if not text.strip():
        raise DeepMotionError(f"the file is empty; expected rows of '{SDD_COLUMNS}'", file=path)
    for code, label in enumerate(LABELS):
        text = text.replace(f'"{label}"', str(code))
    # Every token was checked above: 10 integers per line (the label now a code).
    table = np.fromstring(text, dtype=np.int64, sep=" ").reshape(-1, 10)
    _check_values(path, table)
    order = np.lexsort((table[:, 5], table[:, 0]))
    table = table[order]
    same = table[1:, 0] == table[:-1, 0]
    dup = same & (table[1:, 5] == table[:-1, 5])
    if dup.any():
        i = int(np.argmax(dup))
        first, second = sorted((int(order[i]), int(order[i + 1])))
        raise DeepMotionError(
            f"duplicate row for track {table[i, 0]} at frame {table[i, 5]} (first at line "
            f"{_line_of_row(path, first)}); expected one row per (track_id, frame)",
            file=path,
            line=_line_of_row(path, second),
        )
    relabel = same & (table[1:, 9] != table[:-1, 9])
    if relabel.any():
        i = int(np.argmax(relabel))
        names = list(LABELS)
        raise DeepMotionError(
            f"track {table[i, 0]} changes its label from {names[table[i, 9]]!r} to "
            f"{names[table[i + 1, 9]]!r}; expected one label per track",
            file=path,
            line=_line_of_row(path, int(order[i + 1])),
        )
    names = list(LABELS)
    starts = np.flatnonzero(np.append(True, ~same))
    kinds = {int(table[i, 0]): LABELS[names[table[i, 9]]] for i in starts}
    seen = table[table[:, 6] == 0]
    centre = np.column_stack([(seen[:, 1] + seen[:, 3]) / 2.0, (seen[:, 2] + seen[:, 4]) / 2.0])
    return SddRows(ids=seen[:, 0], frames=seen[:, 5], centre_px=centre, kinds=kinds)


def _check_values(path: Path, table: np.ndarray) -> None:
    """Bounds and box corners of the parsed rows (the syntax is checked already)."""
    checks = [
        (table[:, 0] >= MAX_TRACK_ID, f"expected the track_id to be below {MAX_TRACK_ID:,}"),
        (
            (table[:, 1:5] > MAX_PIXEL).any(axis=1),
            f"a pixel coordinate is out of range; expected 0 <= xmin, ymin, xmax, ymax <= "
            f"{MAX_PIXEL:,}",
        ),
        (
            (table[:, 1] > table[:, 3]) | (table[:, 2] > table[:, 4]),
            "the box's corners are swapped; expected xmin <= xmax and ymin <= ymax",
        ),
    ]
    for bad, message in checks:
        if bad.any():
            i = int(np.argmax(bad))
            raise DeepMotionError(
                f"{message}, got {' '.join(str(v) for v in table[i, :9])}",
                file=path,
                line=_line_of_row(path, i),
            )


def _line_of_row(path: Path, row: int) -> int:
    """The line number of the ``row``-th (0-based) non-blank line of ``path``."""
    seen = -1
    for lineno, line in enumerate(read_lines(path), start=1):
        if line.strip():
            seen += 1
            if seen == row:
                return lineno
    return lineno


def _diagnose(path: Path, lineno: int, line: str) -> None:
    """Raise the error that says what is wrong with ``line`` (one the fast check refused)."""
    tokens = line.split()
    if len(tokens) != 10:
        raise DeepMotionError(
            f"expected 10 columns ({SDD_COLUMNS}), got {len(tokens)}: {shown(line)}",
            file=path,
            line=lineno,
        )
    for name, tok in zip(_COLUMN_NAMES[:9], tokens[:9], strict=True):
        if NUMBER_PATTERN.fullmatch(tok) is None:
            raise DeepMotionError(
                f"expected {name} to be an integer, got {shown(tok, 20)} ({SDD_COLUMNS})",
                file=path,
                line=lineno,
            )
        value = float(tok)
        if value != int(value):
            raise DeepMotionError(
                f"expected {name} to be an integer, got {tok}", file=path, line=lineno
            )
        if value < 0:
            raise DeepMotionError(
                f"{name} {tok} is negative; expected pixels, frames and ids >= 0",
                file=path,
                line=lineno,
            )
        if name in ("lost", "occluded", "generated") and value not in (0, 1):
            raise DeepMotionError(
                f"expected {name} to be 0 or 1, got {tok}", file=path, line=lineno
            )
        if not re.fullmatch(_INT, tok):
            raise DeepMotionError(
                f"expected {name} to be an integer below 10**9 written with digits only, got {tok}",
                file=path,
                line=lineno,
            )
    label = tokens[9]
    known = ", ".join(f'"{k}"' for k in LABELS)
    raise DeepMotionError(
        f"unknown label {shown(label, 30)}; expected one of {known} (in double quotes)",
        file=path,
        line=lineno,
    )


# --------------------------------------------------------------------------- scales

_KEY = re.compile(r"([A-Za-z0-9_.-]+):")
_FIELD = re.compile(r"([A-Za-z0-9_.-]+):[ \t]+(\S+)")


def read_scales(path: Path) -> dict[tuple[str, str], float]:
    """``estimated_scales.yaml``: the metres per pixel of each (scene, video). A strict parser
    of the file's one shape (an unindented scene key, indented video keys, more indented
    ``scale: NUMBER`` and other ``key: value`` fields; ``#`` comments and blank lines allowed):
    anything else is an error naming the line."""
    scales: dict[tuple[str, str], float] = {}
    fields: dict[tuple[str, str], set[str]] = {}
    scene = video = None
    video_indent: int | None = None
    field_indent: int | None = None
    shape = "the shape 'SCENE:' / '  videoN:' / '    scale: NUMBER'"
    for lineno, raw in enumerate(read_lines(path), start=1):
        line = re.sub(r"(^|[ \t])#.*$", "", raw).rstrip()
        if not line:
            continue
        body = line.lstrip(" ")
        indent = len(line) - len(body)
        key = _KEY.fullmatch(body)
        field = _FIELD.fullmatch(body)
        if key and indent == 0:
            scene, video, video_indent = key.group(1), None, None
            continue
        if key and scene is not None and indent > 0 and video_indent in (None, indent):
            video, video_indent, field_indent = key.group(1), indent, None
            if (scene, video) in fields:
                raise DeepMotionError(
                    f"{scene}: {video}: appears twice; expected each video once",
                    file=path,
                    line=lineno,
                )
            fields[(scene, video)] = set()
            continue
        if (
            field
            and video is not None
            and video_indent is not None
            and indent > video_indent
            and field_indent in (None, indent)
        ):
            field_indent = indent
            name, value = field.group(1), field.group(2)
            if name in fields[(scene, video)]:
                raise DeepMotionError(
                    f"{scene}: {video}: {name} appears twice", file=path, line=lineno
                )
            fields[(scene, video)].add(name)
            if name == "scale":
                if NUMBER_PATTERN.fullmatch(value) is None or not (0 < float(value) <= MAX_SCALE_M):
                    raise DeepMotionError(
                        f"expected the scale (metres per pixel) to be a number in "
                        f"(0, {MAX_SCALE_M:g}], got {shown(value, 20)}",
                        file=path,
                        line=lineno,
                    )
                scales[(scene, video)] = float(value)
            continue
        raise DeepMotionError(f"expected {shape}, got {shown(raw)}", file=path, line=lineno)
    return scales


def video_scale(video: Path) -> tuple[float, Path]:
    """The metres per pixel of an SDD video folder, from ``estimated_scales.yaml`` two levels
    above it (the dataset root), and that file."""
    video = video.resolve()
    path = video.parent.parent / SCALES
    if not path.is_file():
        raise DeepMotionError(
            f"file not found; the SDD video {video.parent.name}/{video.name} needs the "
            f"dataset's {SCALES} (metres per pixel) two levels above its folder",
            file=path,
        )
    scales = read_scales(path)
    key = (video.parent.name, video.name)
    if key not in scales:
        raise DeepMotionError(
            f"no scale for {key[0]}: {key[1]}:; expected an entry 'scale: METRES_PER_PIXEL' "
            "for every video loaded",
            file=path,
        )
    return scales[key], path
