"""A scene in the EWAP layout (ETH BIWI Walking Pedestrians): tracks, obstacle map, transforms.

A scene is a folder holding

* ``obsmat.txt``: rows ``frame id pos_x pos_z pos_y v_x v_z v_y`` (metres; z unused),
* ``H.txt``: the 3x3 homography; ``H @ [row, col, 1]`` gives world ``(x, y, w)``, divide by ``w``,
* ``map.png``: the static obstacle map: a pixel is an obstacle where any channel, alpha
  included, is non-zero (:func:`occupancy`),
* optionally ``destinations.txt`` (rows ``x y``) and ``groups.txt`` (rows of person ids).

Any folder in that layout loads; nothing here knows the two ETH sequences by name.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from deepmotion.data.obstacles import ObstacleMap
from deepmotion.errors import DeepMotionError, DeepMotionWarning

OBSMAT_COLUMNS = "frame id pos_x pos_z pos_y v_x v_z v_y"
DEFAULT_DT_S = 0.4
# A position may lie this many pixels outside the map image and still count as covered:
# the ETH annotations were clicked on pixel centres, and one of seq_hotel's lies just past the
# last column.
MAP_COVER_TOLERANCE_PX = 1.5
# A person whose positions all lie within this distance (metres) of each other never moves.
STILL_M = 1e-3
# The largest obstacle map read, in pixels (the ETH maps have about 0.4 million).
MAX_MAP_PIXELS = 25_000_000
# The number syntax of every text file of a scene: plain decimal or scientific notation
# (``12``, ``-0.5``, ``.5``, ``7.8000000e+02``); no underscores, hex, nan or inf, which
# Python's float() would accept. Numbers are separated by spaces, tabs or commas.
NUMBER_PATTERN = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
NUMBER_SYNTAX = "plain decimal or scientific notation such as -1.5 or 7.8e+02"
# Frame numbers and person ids are integers in [0, MAX_ID).
MAX_ID = 2**31
# Bounds on the obsmat.txt columns a scene uses: positions and velocities.
MAX_ABS_POSITION_M = 1e5
MAX_ABS_VELOCITY_MPS = 100.0


@dataclass(frozen=True)
class Track:
    """One person's annotated path: ``frames`` (T,) dataset frame numbers, ``xy_m`` (T, 2)
    positions and ``velocity_mps`` (T, 2) the annotated velocities (obsmat's v_x, v_y)."""

    person_id: int
    frames: np.ndarray
    xy_m: np.ndarray
    velocity_mps: np.ndarray

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def start_xy_m(self) -> np.ndarray:
        return self.xy_m[0]

    @property
    def goal_xy_m(self) -> np.ndarray:
        return self.xy_m[-1]


@dataclass(frozen=True)
class FrameTable:
    """Everyone present at each annotated frame, padded: the fast lookup the simulator uses.

    ``frames`` (F,) sorted frame numbers; ``ids`` (F, P) person ids with -1 as padding;
    ``xy_m`` (F, P, 2) positions and ``velocity_mps`` (F, P, 2) velocities (NaN as padding).
    """

    frames: np.ndarray
    ids: np.ndarray
    xy_m: np.ndarray
    velocity_mps: np.ndarray

    def rows(self, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Table rows of ``frames`` (N,) and whether each frame is annotated at all."""
        frames = np.asarray(frames, dtype=np.int64)
        if len(self.frames) == 0:
            return np.zeros(len(frames), np.int64), np.zeros(len(frames), bool)
        pos = np.minimum(np.searchsorted(self.frames, frames), len(self.frames) - 1)
        return pos, self.frames[pos] == frames

    def lookup(self, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ids (N, P) and positions (N, P, 2) at each of ``frames`` (N,); absent frames: empty."""
        pos, found = self.rows(frames)
        ids = np.where(found[:, None], self.ids[pos], -1)
        xy = np.where(found[:, None, None], self.xy_m[pos], np.nan)
        return ids, xy

    def velocities(self, frames: np.ndarray) -> np.ndarray:
        """Velocities (N, P, 2) at each of ``frames``, aligned with :meth:`lookup`."""
        pos, found = self.rows(frames)
        return np.where(found[:, None, None], self.velocity_mps[pos], np.nan)


@dataclass(frozen=True, eq=False)
class Scene:
    """A loaded EWAP scene. ``people`` lists the person ids in ascending order."""

    name: str
    folder: Path
    dt_s: float
    frame_step: int
    tracks: dict[int, Track]
    obstacle_map: ObstacleMap
    destinations_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    groups: tuple[tuple[int, ...], ...] = ()
    frame_table: FrameTable = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "frame_table", _build_frame_table(self.tracks))

    @property
    def people(self) -> list[int]:
        return sorted(self.tracks)

    @property
    def frames(self) -> np.ndarray:
        """All annotated frame numbers, sorted."""
        return self.frame_table.frames

    @property
    def duration_s(self) -> float:
        if len(self.frames) == 0:
            return 0.0
        return float(self.frames[-1] - self.frames[0]) / self.frame_step * self.dt_s

    def track(self, person_id: int) -> Track:
        try:
            return self.tracks[int(person_id)]
        except KeyError:
            raise DeepMotionError(
                f"scene {self.name!r} has no person {person_id}; its ids run from "
                f"{self.people[0]} to {self.people[-1]}"
            ) from None

    def positions_at(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """Who is where at a dataset frame: ids (P,) and positions (P, 2) in metres."""
        ids, xy = self.frame_table.lookup(np.array([frame]))
        keep = ids[0] >= 0
        return ids[0][keep], xy[0][keep]

    def positions_on_obstacles(self) -> float:
        """Fraction of annotated positions that fall on obstacle pixels."""
        xy = np.concatenate([t.xy_m for t in self.tracks.values()])
        return float(self.obstacle_map.is_occupied(xy).mean())

    @property
    def usable_people(self) -> list[int]:
        """The people with at least two annotated positions: a step to learn from and an
        episode to run (a start and a later goal). Everyone else is left out of splits,
        samples and episodes."""
        return [p for p in self.people if len(self.tracks[p]) >= 2]

    def person_speed_mps(self, person_id: int) -> float:
        """A person's mean speed (m/s): recorded path length over recorded duration (the
        frame span, so missing annotations do not count as standing still); 0 for a person
        with a single position."""
        track = self.track(person_id)
        if len(track) < 2:
            return 0.0
        length_m = float(np.linalg.norm(np.diff(track.xy_m, axis=0), axis=1).sum())
        duration_s = float(track.frames[-1] - track.frames[0]) / self.frame_step * self.dt_s
        return length_m / duration_s

    def mean_speed_mps(self, people: list[int] | None = None) -> float:
        """The average over ``people`` (default: the usable people) of each one's
        :meth:`person_speed_mps`; 0 if there is nobody."""
        ids = self.usable_people if people is None else [int(p) for p in people]
        return pooled_mean_speed_mps([self], [(self.name, p) for p in ids]) if ids else 0.0


def pooled_mean_speed_mps(scenes: list[Scene], people: list[tuple[str, int]]) -> float:
    """The average over ``people`` ((scene name, id) pairs, pooled over ``scenes``) of each
    one's mean speed (:meth:`Scene.person_speed_mps`), in m/s."""
    by_name = {s.name: s for s in scenes}
    speeds = [by_name[name].person_speed_mps(pid) for name, pid in people if name in by_name]
    if not speeds:
        raise DeepMotionError("no people to take a mean speed from (is the training set empty?)")
    return float(np.mean(speeds))


def _build_frame_table(tracks: dict[int, Track]) -> FrameTable:
    if not tracks:
        empty = np.zeros((0, 0, 2))
        return FrameTable(np.zeros(0, np.int64), np.zeros((0, 0), np.int64), empty, empty)
    frames = np.concatenate([t.frames for t in tracks.values()])
    ids = np.concatenate([np.full(len(t), pid) for pid, t in tracks.items()])
    xy = np.concatenate([t.xy_m for t in tracks.values()])
    vel = np.concatenate([t.velocity_mps for t in tracks.values()])
    unique, inverse = np.unique(frames, return_inverse=True)
    order = np.argsort(inverse, kind="stable")
    counts = np.bincount(inverse, minlength=len(unique))
    slot = np.arange(len(frames)) - np.repeat(np.cumsum(counts) - counts, counts)
    table_ids = np.full((len(unique), counts.max()), -1, dtype=np.int64)
    table_xy = np.full((len(unique), counts.max(), 2), np.nan)
    table_ids[inverse[order], slot] = ids[order]
    table_xy[inverse[order], slot] = xy[order]
    table_vel = np.full_like(table_xy, np.nan)
    table_vel[inverse[order], slot] = vel[order]
    return FrameTable(unique.astype(np.int64), table_ids, table_xy, table_vel)


# --------------------------------------------------------------------------- parsing


def _check_is_file(path: Path) -> None:
    if path.is_dir():
        raise DeepMotionError("is a folder; expected a file of the EWAP layout here", file=path)
    if not path.is_file():
        raise DeepMotionError(
            "file not found; a scene folder in the EWAP layout needs it", file=path
        )


def _cannot_read(path: Path, err: OSError) -> DeepMotionError:
    return DeepMotionError(
        f"cannot be read ({err.strerror or type(err).__name__}); expected a readable file",
        file=path,
    )


def _read_lines(path: Path) -> list[str]:
    _check_is_file(path)
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError as err:
        raise DeepMotionError(f"not a text file ({err.reason})", file=path) from None
    except OSError as err:  # permissions, I/O errors, a folder after all
        raise _cannot_read(path, err) from None
    return text.splitlines()  # handles LF, CRLF and CR line endings


def _shown(line: str, limit: int = 80) -> str:
    """``line`` stripped, quoted, and cut to ``limit`` characters for an error message."""
    text = line.strip()
    return repr(text if len(text) <= limit else text[:limit] + "...")


def _parse_numbers(path: Path, lineno: int, line: str, expected: str) -> list[float]:
    """The numbers of one line, in the strict syntax of :data:`NUMBER_PATTERN`, all finite."""
    values = []
    for tok in line.replace(",", " ").split():
        if NUMBER_PATTERN.fullmatch(tok) is None:
            if tok.lower().lstrip("+-") in ("nan", "inf", "infinity"):
                raise DeepMotionError(
                    f"expected finite numbers ({expected}), got {_shown(line)}",
                    file=path,
                    line=lineno,
                )
            raise DeepMotionError(
                f"expected {expected}, got {_shown(line)} ({_shown(tok, 20)} is not a number in "
                f"{NUMBER_SYNTAX}; no underscores, hex, nan or inf)",
                file=path,
                line=lineno,
            )
        value = float(tok)
        if not math.isfinite(value):  # e.g. 1e400
            raise DeepMotionError(
                f"expected finite numbers ({expected}), got {_shown(line)}", file=path, line=lineno
            )
        values.append(value)
    return values


def _check_id(value: float, what: str, path: Path, lineno: int) -> int:
    """``value`` as an integer id in [0, MAX_ID), or an error naming ``what``."""
    if not (value == int(value) and 0 <= value < MAX_ID):
        raise DeepMotionError(
            f"expected {what} to be an integer in [0, 2**31), got {value:g}", file=path, line=lineno
        )
    return int(value)


def _check_bound(value: float, bound: float, what: str, unit: str, path: Path, lineno: int) -> None:
    if abs(value) > bound:
        raise DeepMotionError(
            f"{what} {value:g} {unit} is out of range; expected |{what}| <= {bound:g} {unit}",
            file=path,
            line=lineno,
        )


def read_homography(path: Path) -> np.ndarray:
    rows = []
    for lineno, line in enumerate(_read_lines(path), start=1):
        if not line.strip():
            continue
        values = _parse_numbers(path, lineno, line, "3 numbers per row of the 3x3 homography")
        if len(values) != 3:
            raise DeepMotionError(
                f"expected 3 numbers per row of the 3x3 homography, got {len(values)}",
                file=path,
                line=lineno,
            )
        rows.append(values)
    if len(rows) != 3:
        raise DeepMotionError(f"expected 3 rows of a 3x3 homography, got {len(rows)}", file=path)
    homography = np.array(rows, dtype=np.float64)
    scale = np.abs(homography).max()
    if scale == 0 or abs(np.linalg.det(homography / scale)) < 1e-12:
        raise DeepMotionError(
            "the homography is singular (determinant ~0); expected an invertible 3x3 matrix",
            file=path,
        )
    return homography


def read_obsmat(path: Path) -> dict[int, Track]:
    """Parse ``obsmat.txt`` into tracks, checking every row."""
    rows: list[tuple[int, int, float, float, float, float]] = []
    seen: dict[tuple[int, int], int] = {}
    for lineno, line in enumerate(_read_lines(path), start=1):
        if not line.strip():
            continue
        values = _parse_numbers(path, lineno, line, f"8 numbers ({OBSMAT_COLUMNS})")
        if len(values) != 8:
            raise DeepMotionError(
                f"expected 8 numbers ({OBSMAT_COLUMNS}), got {len(values)}", file=path, line=lineno
            )
        key = (
            _check_id(values[0], "the frame number", path, lineno),
            _check_id(values[1], "the person id", path, lineno),
        )
        for column, index in (("pos_x", 2), ("pos_y", 4)):
            _check_bound(values[index], MAX_ABS_POSITION_M, column, "m", path, lineno)
        for column, index in (("v_x", 5), ("v_y", 7)):
            _check_bound(values[index], MAX_ABS_VELOCITY_MPS, column, "m/s", path, lineno)
        if key in seen:
            raise DeepMotionError(
                f"duplicate row for frame {key[0]} and person {key[1]} (first at line {seen[key]}); "
                "expected one row per (frame, id)",
                file=path,
                line=lineno,
            )
        seen[key] = lineno
        rows.append((key[0], key[1], values[2], values[4], values[5], values[7]))
    if not rows:
        raise DeepMotionError(f"the file is empty; expected rows of '{OBSMAT_COLUMNS}'", file=path)
    table = np.array(rows, dtype=np.float64)
    order = np.lexsort((table[:, 0], table[:, 1]))
    table = table[order]
    tracks: dict[int, Track] = {}
    ids, starts = np.unique(table[:, 1].astype(np.int64), return_index=True)
    ends = np.append(starts[1:], len(table))
    for pid, lo, hi in zip(ids, starts, ends, strict=True):
        tracks[int(pid)] = Track(
            person_id=int(pid),
            frames=table[lo:hi, 0].astype(np.int64),
            xy_m=table[lo:hi, 2:4].copy(),
            velocity_mps=table[lo:hi, 4:6].copy(),
        )
    return tracks


def read_map(path: Path) -> np.ndarray:
    """The obstacle map: True where a pixel is an obstacle. At most :data:`MAX_MAP_PIXELS`."""
    _check_is_file(path)
    too_big = (
        f"expected a map of at most {MAX_MAP_PIXELS:,} pixels (MAX_MAP_PIXELS, e.g. 5000 x 5000)"
    )
    try:
        with warnings.catch_warnings():
            # PIL warns above its own limit (89 megapixels); ours is lower and refused below.
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            image = Image.open(path)
        with image:
            width, height = image.size
            if width * height > MAX_MAP_PIXELS:
                raise DeepMotionError(
                    f"the map is {width} x {height} = {width * height:,} pixels; {too_big}",
                    file=path,
                )
            occupied = occupancy(image)
    except Image.DecompressionBombError:
        raise DeepMotionError(
            f"the map has more pixels than PIL will open; {too_big}", file=path
        ) from None
    except UnidentifiedImageError as err:
        raise DeepMotionError(
            f"expected a PNG image of the obstacle map ({err})", file=path
        ) from None
    except OSError as err:
        if err.errno is not None:  # permissions, I/O errors
            raise _cannot_read(path, err) from None
        raise DeepMotionError(
            f"expected a PNG image of the obstacle map ({err})", file=path
        ) from None
    except (ValueError, SyntaxError) as err:  # PIL's reports of some broken files
        raise DeepMotionError(
            f"expected a PNG image of the obstacle map ({err})", file=path
        ) from None
    if occupied.ndim != 2 or occupied.size == 0:
        raise DeepMotionError("expected a non-empty 2-D obstacle image", file=path)
    return occupied


def occupancy(image: Image.Image) -> np.ndarray:
    """True where a pixel is an obstacle: where ANY channel is non-zero, alpha included (a
    map drawn only in the alpha channel keeps its obstacles). Free space is 0 in every
    channel: black, and for an image with transparency, transparent black. A palette image
    is read through its palette (with its transparency, if it has one)."""
    if image.mode in ("P", "PA"):
        has_alpha = image.mode == "PA" or "transparency" in image.info
        image = image.convert("RGBA" if has_alpha else "RGB")
    elif image.mode not in ("1", "L", "LA", "La", "I", "I;16", "F", "RGB", "RGBA", "RGBa"):
        image = image.convert("RGBA" if "A" in image.getbands() else "RGB")
    pixels = np.asarray(image)
    if pixels.ndim == 3:
        return (pixels != 0).any(axis=2)
    return pixels != 0


def read_destinations(path: Path) -> np.ndarray:
    if not path.exists():
        return np.zeros((0, 2))
    points = []
    for lineno, line in enumerate(_read_lines(path), start=1):
        if not line.strip():
            continue
        values = _parse_numbers(path, lineno, line, "2 numbers (x y) per destination")
        if len(values) != 2:
            raise DeepMotionError(
                f"expected 2 numbers (x y) per destination, got {len(values)}",
                file=path,
                line=lineno,
            )
        points.append(values)  # not bounded: unused, and seq_hotel's hold 2.7e5 m
    return np.array(points, dtype=np.float64).reshape(-1, 2)


def read_groups(path: Path) -> tuple[tuple[int, ...], ...]:
    if not path.exists():
        return ()
    groups = []
    for lineno, line in enumerate(_read_lines(path), start=1):
        if not line.strip():
            continue
        values = _parse_numbers(path, lineno, line, "person ids separated by spaces")
        groups.append(tuple(_check_id(v, "a person id", path, lineno) for v in values))
    return tuple(groups)


def _infer_frame_step(tracks: dict[int, Track], path: Path) -> int:
    steps = np.concatenate([np.diff(t.frames) for t in tracks.values() if len(t) > 1] or [[]])
    if len(steps) == 0:
        raise DeepMotionError(
            "no person has two annotated frames; expected tracks to infer the frame step", file=path
        )
    values, counts = np.unique(steps.astype(np.int64), return_counts=True)
    return int(values[np.argmax(counts)])


def _check_map_in_front(obstacle_map: ObstacleMap, path: Path) -> None:
    """Every pixel of the map must map to a finite world point: the homography's ``w`` (affine
    in row and col, so extreme at the image's corners) keeps one sign, away from 0."""
    rows, cols = obstacle_map.shape_px
    corners = np.array(
        [
            [-0.5, -0.5, 1.0],
            [-0.5, cols - 0.5, 1.0],
            [rows - 0.5, -0.5, 1.0],
            [rows - 0.5, cols - 0.5, 1.0],
        ]
    )
    w = corners @ obstacle_map.homography[2]
    scale = np.abs(corners @ obstacle_map.homography[:2].T).max() + np.abs(w).max()
    if not (np.all(w > 1e-9 * scale) or np.all(w < -1e-9 * scale)):
        raise DeepMotionError(
            f"the homography sends part of the {rows}x{cols} map to infinity (w = H[2] . "
            "[row, col, 1] changes sign or reaches 0 across the image); expected a homography "
            "that maps every map pixel to a finite world point",
            file=path,
        )


def _check_map_covers(tracks: dict[int, Track], obstacle_map: ObstacleMap, obsmat: Path) -> None:
    rows, cols = obstacle_map.shape_px
    tol = MAP_COVER_TOLERANCE_PX
    for track in tracks.values():
        with np.errstate(divide="ignore", invalid="ignore"):  # a point on H's horizon: inf
            rc = obstacle_map.world_to_pixel(track.xy_m)
        bad = (
            ~np.isfinite(rc).all(axis=1)
            | (rc[:, 0] < -tol)
            | (rc[:, 0] > rows - 1 + tol)
            | (rc[:, 1] < -tol)
            | (rc[:, 1] > cols - 1 + tol)
        )
        if bad.any():
            i = int(np.argmax(bad))
            raise DeepMotionError(
                f"person {track.person_id} at frame {track.frames[i]} stands at "
                f"({track.xy_m[i, 0]:.2f}, {track.xy_m[i, 1]:.2f}) m, which maps to pixel "
                f"(row {rc[i, 0]:.1f}, col {rc[i, 1]:.1f}) outside the {rows}x{cols} map; "
                "expected map.png and H.txt to cover every annotated position",
                file=obsmat,
            )


def _warn_if_degenerate(tracks: dict[int, Track], occupied: np.ndarray, folder: Path) -> None:
    """A :class:`DeepMotionWarning` for a scene that loads but cannot mean much: a map that
    is obstacle everywhere, or tracks of which none ever moves."""
    if occupied.all():
        warnings.warn(
            DeepMotionWarning(
                "every pixel of the map is an obstacle (a pixel is free only where every "
                "channel, alpha included, is 0); the LiDAR sees walls everywhere",
                file=folder / "map.png",
            ),
            stacklevel=3,
        )
    if all(np.ptp(t.xy_m, axis=0).max() <= STILL_M for t in tracks.values()):
        warnings.warn(
            DeepMotionWarning(
                f"no person ever moves (every track stays within {STILL_M * 1e3:g} mm of its "
                "first position); every episode starts at its goal and there is nothing to "
                "imitate",
                file=folder / "obsmat.txt",
            ),
            stacklevel=3,
        )


def load_scene(folder: str | Path, *, dt_s: float = DEFAULT_DT_S, name: str | None = None) -> Scene:
    """Load a folder in the EWAP layout into a :class:`Scene`.

    ``dt_s`` is the time between consecutive annotated frames (0.4 s for ETH BIWI). Raises
    :class:`~deepmotion.errors.DeepMotionError` naming the file (and line) on invalid input,
    and warns (:class:`~deepmotion.errors.DeepMotionWarning`) for a map that is all obstacle
    or a scene where no person ever moves.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DeepMotionError(
            "scene folder not found; expected a folder with obsmat.txt, H.txt and map.png",
            file=folder,
        )
    homography = read_homography(folder / "H.txt")
    tracks = read_obsmat(folder / "obsmat.txt")
    occupied = read_map(folder / "map.png")
    obstacle_map = ObstacleMap(
        occupied=occupied, homography=homography, source=str(folder / "map.png")
    )
    _check_map_in_front(obstacle_map, folder / "H.txt")
    _check_map_covers(tracks, obstacle_map, folder / "obsmat.txt")
    _warn_if_degenerate(tracks, occupied, folder)
    return Scene(
        name=name or folder.resolve().name,
        folder=folder,
        dt_s=float(dt_s),
        frame_step=_infer_frame_step(tracks, folder / "obsmat.txt"),
        tracks=tracks,
        obstacle_map=obstacle_map,
        destinations_m=read_destinations(folder / "destinations.txt"),
        groups=read_groups(folder / "groups.txt"),
    )


def load_scenes(folders: list[str | Path], *, dt_s: float = DEFAULT_DT_S) -> list[Scene]:
    """Load several scenes; a folder holding no obsmat.txt but scene subfolders expands to them."""
    scenes = []
    for folder in folders:
        folder = Path(folder)
        if folder.is_dir() and not (folder / "obsmat.txt").exists():
            try:
                children = sorted(p for p in folder.iterdir() if (p / "obsmat.txt").is_file())
            except OSError as err:
                raise DeepMotionError(
                    f"cannot list the folder ({err.strerror or type(err).__name__}); expected a "
                    "readable scene folder or a folder of scene folders",
                    file=folder,
                ) from None
            if children:
                scenes.extend(load_scene(c, dt_s=dt_s) for c in children)
                continue
        scenes.append(load_scene(folder, dt_s=dt_s))
    names = [s.name for s in scenes]
    if len(set(names)) != len(names):
        raise DeepMotionError(f"two scenes share a name ({names}); rename one folder")
    return scenes
