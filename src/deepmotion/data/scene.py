"""A scene: its agents' tracks, the static obstacle map (or none), and how they are loaded.

A scene is either

* a folder in the EWAP layout (ETH BIWI Walking Pedestrians; :mod:`deepmotion.data.ewap`):
  ``obsmat.txt``, ``H.txt`` and optionally ``map.png``, ``destinations.txt``, ``groups.txt``;
* one file in the four-column format (``frame person x y``;
  :mod:`deepmotion.data.four_column`);
* a Stanford Drone Dataset video folder (``SCENE/videoN/annotations.txt``, pixel boxes at
  30 fps, labelled pedestrians, bikers, skaters, carts, cars and buses;
  :mod:`deepmotion.data.sdd`);
* or an Edinburgh Informatics Forum tracks file (``tracks.DAY.txt``, pixel centres at about
  9 fps; :mod:`deepmotion.data.edinburgh`).

The first two are annotated at 2.5 Hz and read as they are; SDD and Edinburgh are resampled
onto the 0.4 s step (:mod:`deepmotion.data.resample`). Only pedestrians are replaced by the
robot and imitated; the other agents are in every scan and contact count
(:mod:`deepmotion.data.kinds`).

A scene without ``map.png`` (every source but EWAP with a map) has no static obstacles: its
``obstacle_map`` is :meth:`ObstacleMap.empty` (``Scene.has_map`` is False), so the LiDAR sees
people only and nothing stops the robot. Any folder or file in these formats loads; nothing
here knows the ETH, UCY, SDD or Edinburgh scenes by name.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from deepmotion.data import edinburgh, sdd
from deepmotion.data.ewap import (
    MAX_MAP_PIXELS,
    OBSMAT_COLUMNS,
    check_map_covers,
    check_map_in_front,
    read_destinations,
    read_groups,
    read_homography,
    read_map,
    read_obsmat,
)
from deepmotion.data.four_column import (
    check_velocities,
    looks_like_four_column,
    read_four_column_lines,
    velocities_from_positions,
)
from deepmotion.data.kinds import AGENT_KINDS, PEDESTRIAN, check_kind
from deepmotion.data.obstacles import ObstacleMap
from deepmotion.data.parsing import MAX_ABS_POSITION_M, MAX_ABS_VELOCITY_MPS, MAX_ID
from deepmotion.data.resample import (
    MAX_GAP_S,
    PIECE_BASE,
    Resampled,
    grid_frames_per_step,
    resample_tracks,
)
from deepmotion.errors import DeepMotionError, DeepMotionWarning

__all__ = [
    "AGENT_KINDS",
    "DEFAULT_DT_S",
    "MAX_ABS_POSITION_M",
    "MAX_ABS_VELOCITY_MPS",
    "MAX_ID",
    "MAX_MAP_PIXELS",
    "OBSMAT_COLUMNS",
    "PEDESTRIAN",
    "FrameTable",
    "ObstacleMap",
    "Scene",
    "Track",
    "load_scene",
    "load_scenes",
    "pooled_mean_speed_mps",
    "scene_paths",
]

DEFAULT_DT_S = 0.4
# A person whose positions all lie within this distance (metres) of each other never moves.
STILL_M = 1e-3
# The most cells (annotated frames x most people present in one frame) of a scene's frame
# table, 40 bytes each (id, position, velocity); the ETH and UCY scenes have 17,000 to 39,000.
MAX_FRAME_TABLE_CELLS = 20_000_000
# The suffix of a four-column scene file looked for in a data folder.
FOUR_COLUMN_SUFFIX = ".txt"


@dataclass(frozen=True)
class Track:
    """One agent's annotated path: ``frames`` (T,) dataset frame numbers, ``xy_m`` (T, 2)
    positions and ``velocity_mps`` (T, 2) the annotated velocities (obsmat's v_x, v_y).
    ``kind`` is one of :data:`~deepmotion.data.kinds.AGENT_KINDS`: ``"pedestrian"`` (every
    EWAP and four-column track) or another agent (a biker, skater, cart, car or bus)."""

    person_id: int
    frames: np.ndarray
    xy_m: np.ndarray
    velocity_mps: np.ndarray
    kind: str = PEDESTRIAN

    def __post_init__(self) -> None:
        check_kind(self.kind)

    @property
    def is_pedestrian(self) -> bool:
        return self.kind == PEDESTRIAN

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
    """A loaded scene. ``tracks`` holds every agent (pedestrians and other agents, by id);
    :attr:`people` lists the pedestrians' ids in ascending order, :attr:`other_agents` the
    others', :attr:`agents` everyone's. ``folder`` is the EWAP folder, the four-column or
    Edinburgh file, or the SDD video folder it was loaded from; ``obstacle_map`` is
    :meth:`ObstacleMap.empty` for a scene without a map (see :attr:`has_map`)."""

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
        object.__setattr__(self, "frame_table", _build_frame_table(self.tracks, self.folder))

    @property
    def agents(self) -> list[int]:
        """Every agent's id (pedestrians and others), ascending: everyone in
        :attr:`frame_table`, the scans and the contact counts."""
        return sorted(self.tracks)

    @property
    def people(self) -> list[int]:
        """The pedestrians' ids, ascending (every id of an EWAP or four-column scene)."""
        return sorted(p for p, t in self.tracks.items() if t.is_pedestrian)

    @property
    def other_agents(self) -> list[int]:
        """The ids of the agents that are not pedestrians (moving obstacles), ascending."""
        return sorted(p for p, t in self.tracks.items() if not t.is_pedestrian)

    def agent_counts(self) -> dict[str, int]:
        """How many agents of each kind the scene holds (kinds with none left out), in the
        order of :data:`AGENT_KINDS`."""
        kinds = [t.kind for t in self.tracks.values()]
        return {k: kinds.count(k) for k in AGENT_KINDS if k in kinds}

    @property
    def has_map(self) -> bool:
        """Whether the scene has a static obstacle map (False: people are the only obstacles)."""
        return not self.obstacle_map.is_empty

    def world_bounds_m(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper world corners (m) of the scene's box: the map's footprint
        (:meth:`ObstacleMap.world_bounds_m`), or for a scene without a map the box around
        every annotated position."""
        if self.has_map:
            return self.obstacle_map.world_bounds_m()
        xy = np.concatenate([t.xy_m for t in self.tracks.values()])
        return xy.min(axis=0), xy.max(axis=0)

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
                f"{self.agents[0]} to {self.agents[-1]}"
            ) from None

    def positions_at(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """Who is where at a dataset frame: ids (P,) and positions (P, 2) in metres."""
        ids, xy = self.frame_table.lookup(np.array([frame]))
        keep = ids[0] >= 0
        return ids[0][keep], xy[0][keep]

    def positions_on_obstacles(self) -> float:
        """Fraction of annotated positions that fall on obstacle pixels (0 without a map)."""
        xy = np.concatenate([t.xy_m for t in self.tracks.values()])
        return float(self.obstacle_map.is_occupied(xy).mean())

    @property
    def usable_people(self) -> list[int]:
        """The pedestrians with at least two annotated positions: a step to learn from and an
        episode to run (a start and a later goal). Everyone else (a pedestrian seen once, and
        every other agent: bikers, skaters, carts, cars, buses) is left out of splits, samples
        and episodes; they stay in the scans and the contact counts."""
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


def scene_folders(scenes: list[Scene]) -> dict[str, str]:
    """Where each scene was loaded from, ``{name: absolute path}`` (each loads again with
    :func:`load_scene`): what a checkpoint records of the scenes it was trained and tested on."""
    return {s.name: str(Path(s.folder).resolve()) for s in scenes}


def _build_frame_table(tracks: dict[int, Track], source: Path | None = None) -> FrameTable:
    """The :class:`FrameTable` of ``tracks``; refused up front (naming ``source``, the scene's
    folder or file) when it would exceed :data:`MAX_FRAME_TABLE_CELLS`."""
    if not tracks:
        empty = np.zeros((0, 0, 2))
        return FrameTable(np.zeros(0, np.int64), np.zeros((0, 0), np.int64), empty, empty)
    frames = np.concatenate([t.frames for t in tracks.values()])
    unique, inverse = np.unique(frames, return_inverse=True)
    del frames
    counts = np.bincount(inverse, minlength=len(unique))
    _check_frame_table_size(len(unique), int(counts.max()), source)
    # each annotation's slot in its frame's row: its rank there, in the order of the tracks
    order = np.argsort(inverse, kind="stable")
    slot = np.empty(len(inverse), dtype=np.int64)
    slot[order] = np.arange(len(inverse)) - np.repeat(np.cumsum(counts) - counts, counts)
    del order
    width = int(counts.max())
    table_ids = np.full((len(unique), width), -1, dtype=np.int64)
    lengths = [len(t) for t in tracks.values()]
    table_ids[inverse, slot] = np.repeat(np.fromiter(tracks, np.int64, len(tracks)), lengths)
    # one column at a time, to keep the memory of a big scene's copies low
    table_xy = np.full((len(unique), width, 2), np.nan)
    table_xy[inverse, slot] = np.concatenate([t.xy_m for t in tracks.values()])
    table_vel = np.full_like(table_xy, np.nan)
    table_vel[inverse, slot] = np.concatenate([t.velocity_mps for t in tracks.values()])
    return FrameTable(unique.astype(np.int64), table_ids, table_xy, table_vel)


def _check_frame_table_size(n_frames: int, most_present: int, source: Path | None) -> None:
    """A one-line error when a frame table of ``n_frames`` x ``most_present`` cells would
    exceed :data:`MAX_FRAME_TABLE_CELLS` (before anything of that size is allocated)."""
    cells = n_frames * most_present
    if cells <= MAX_FRAME_TABLE_CELLS:
        return
    file = None
    if source is not None:
        file = source / "obsmat.txt" if source.is_dir() else source
    raise DeepMotionError(
        f"{n_frames:,} annotated frames and up to {most_present:,} people in one frame make a "
        f"table of who is where at each frame of {cells:,} cells; expected at most "
        f"{MAX_FRAME_TABLE_CELLS:,} (MAX_FRAME_TABLE_CELLS, {MAX_FRAME_TABLE_CELLS * 40 / 1e9:.1f} "
        "GB): split the recording into shorter scenes",
        file=file,
    )


# --------------------------------------------------------------------------- loading


def _tracks(table: np.ndarray) -> dict[int, Track]:
    """Tracks from an annotation table (N, 6): ``frame, person id, x, y, v_x, v_y`` (metres,
    m/s), sorted by person, then frame."""
    ids, starts = np.unique(table[:, 1].astype(np.int64), return_index=True)
    ends = np.append(starts[1:], len(table))
    return {
        int(pid): Track(
            person_id=int(pid),
            frames=table[lo:hi, 0].astype(np.int64),
            xy_m=table[lo:hi, 2:4].copy(),
            velocity_mps=table[lo:hi, 4:6].copy(),
        )
        for pid, lo, hi in zip(ids, starts, ends, strict=True)
    }


def _infer_frame_step(table: np.ndarray, path: Path) -> int:
    """The most common frame difference between consecutive annotations of one person in
    ``table`` (rows ``frame, person id, ...`` sorted by person, then frame)."""
    same_person = table[1:, 1] == table[:-1, 1]
    steps = np.diff(table[:, 0])[same_person]
    if len(steps) == 0:
        raise DeepMotionError(
            "no person has two annotated frames; expected tracks to infer the frame step", file=path
        )
    values, counts = np.unique(steps.astype(np.int64), return_counts=True)
    return int(values[np.argmax(counts)])


def _warn_if_degenerate(
    tracks: dict[int, Track], occupied: np.ndarray | None, map_file: Path, tracks_file: Path
) -> None:
    """A :class:`DeepMotionWarning` for a scene that loads but cannot mean much: a map that
    is obstacle everywhere, or tracks of which none ever moves."""
    if occupied is not None and occupied.all():
        warnings.warn(
            DeepMotionWarning(
                "every pixel of the map is an obstacle (a pixel is free only where every "
                "channel, alpha included, is 0); the LiDAR sees walls everywhere",
                file=map_file,
            ),
            stacklevel=4,
        )
    if all(np.ptp(t.xy_m, axis=0).max() <= STILL_M for t in tracks.values()):
        warnings.warn(
            DeepMotionWarning(
                f"no person ever moves (every track stays within {STILL_M * 1e3:g} mm of its "
                "first position); every episode starts at its goal and there is nothing to "
                "imitate",
                file=tracks_file,
            ),
            stacklevel=4,
        )


def _load_ewap(folder: Path, dt_s: float, name: str | None) -> Scene:
    """A folder in the EWAP layout; ``map.png`` optional (and ``H.txt`` then too)."""
    map_file, h_file, obsmat = folder / "map.png", folder / "H.txt", folder / "obsmat.txt"
    has_map = map_file.exists()
    if has_map and not h_file.exists():
        raise DeepMotionError(
            "file not found; a scene folder with a map.png needs it to place the map "
            "(without map.png it is optional)",
            file=h_file,
        )
    homography = read_homography(h_file) if h_file.exists() else np.eye(3)
    table = read_obsmat(obsmat)
    occupied = None
    obstacle_map = ObstacleMap.empty()
    if has_map:
        occupied = read_map(map_file)
        obstacle_map = ObstacleMap(occupied=occupied, homography=homography, source=str(map_file))
        check_map_in_front(obstacle_map, h_file)
        check_map_covers(table, obstacle_map, obsmat)
    tracks = _tracks(table)
    _warn_if_degenerate(tracks, occupied, map_file, obsmat)
    return Scene(
        name=name or folder.resolve().name,
        folder=folder,
        dt_s=float(dt_s),
        frame_step=_infer_frame_step(table, obsmat),
        tracks=tracks,
        obstacle_map=obstacle_map,
        destinations_m=read_destinations(folder / "destinations.txt"),
        groups=read_groups(folder / "groups.txt"),
    )


def _load_four_column(path: Path, dt_s: float, name: str | None) -> Scene:
    """A four-column file (``frame person x y``): no map, velocities from the positions."""
    table, lines = read_four_column_lines(path)
    frame_step = _infer_frame_step(table, path)
    velocity = np.zeros((len(table), 2))
    _, starts = np.unique(table[:, 1].astype(np.int64), return_index=True)
    ends = np.append(starts[1:], len(table))
    for lo, hi in zip(starts, ends, strict=True):
        velocity[lo:hi] = velocities_from_positions(
            table[lo:hi, 0], table[lo:hi, 2:4], float(dt_s) / frame_step
        )
    check_velocities(path, table, velocity, lines)
    tracks = _tracks(np.column_stack([table, velocity]))
    _warn_if_degenerate(tracks, None, path, path)
    return Scene(
        name=name or path.stem,
        folder=path,
        dt_s=float(dt_s),
        frame_step=frame_step,
        tracks=tracks,
        obstacle_map=ObstacleMap.empty(),
    )


def _resampled_scene(
    res: Resampled,
    scale_m: float,
    kinds: dict[int, str],
    *,
    name: str,
    folder: Path,
    dt_s: float,
    frame_step: int,
    warn_file: Path,
) -> Scene:
    """A scene from tracks resampled onto the grid (pixels times ``scale_m``, image y
    flipped: world y up); ``kinds`` by source track id; frame = grid step * ``frame_step``."""
    if len(res.ids) == 0:
        raise DeepMotionError(
            "no track holds a position at a time of the 0.4 s grid; expected tracks longer "
            "than a step",
            file=warn_file,
        )
    xy = np.column_stack([res.xy[:, 0] * scale_m, -res.xy[:, 1] * scale_m])
    velocity = np.zeros_like(xy)
    _, starts = np.unique(res.ids, return_index=True)
    ends = np.append(starts[1:], len(res.ids))
    for lo, hi in zip(starts, ends, strict=True):
        velocity[lo:hi] = velocities_from_positions(res.k[lo:hi], xy[lo:hi], float(dt_s))
    frames = res.k * frame_step
    tracks = {
        int(res.ids[lo]): Track(
            person_id=int(res.ids[lo]),
            frames=frames[lo:hi].astype(np.int64),
            xy_m=xy[lo:hi],
            velocity_mps=velocity[lo:hi],
            kind=kinds[int(res.ids[lo]) // PIECE_BASE],
        )
        for lo, hi in zip(starts, ends, strict=True)
    }
    _warn_if_degenerate(tracks, None, warn_file, warn_file)
    return Scene(
        name=name,
        folder=folder,
        dt_s=float(dt_s),
        frame_step=frame_step,
        tracks=tracks,
        obstacle_map=ObstacleMap.empty(),
    )


def _load_sdd(video: Path, dt_s: float, name: str | None) -> Scene:
    """An SDD video folder (:mod:`deepmotion.data.sdd`): boxes' centres in metres, resampled."""
    scale_m, _ = sdd.video_scale(video)
    annotations = video / sdd.ANNOTATIONS
    rows = sdd.read_annotations(annotations)
    per_step = grid_frames_per_step(sdd.FPS, dt_s)
    res = resample_tracks(
        rows.ids, rows.frames, rows.centre_px, per_step, MAX_GAP_S * sdd.FPS, annotations
    )
    step = per_step.numerator if per_step.denominator == 1 else 1
    return _resampled_scene(
        res,
        scale_m,
        rows.kinds,
        name=name or sdd.scene_name(video),
        folder=video,
        dt_s=dt_s,
        frame_step=step,
        warn_file=annotations,
    )


def _load_edinburgh(path: Path, dt_s: float, name: str | None) -> Scene:
    """An Edinburgh tracks file (:mod:`deepmotion.data.edinburgh`): one day, one scene."""
    found = edinburgh.read_tracks(path)
    res = resample_tracks(
        found.ids,
        found.frames,
        found.xy_px,
        grid_frames_per_step(edinburgh.FPS, dt_s),
        MAX_GAP_S * edinburgh.FPS,
        path,
        breaks=found.joins,  # a repeated frame: the tracker joined two targets; cut there
    )
    return _resampled_scene(
        res,
        edinburgh.PIXEL_M,
        dict.fromkeys((int(i) for i in np.unique(found.ids)), PEDESTRIAN),
        name=name or edinburgh.scene_name(path),
        folder=path,
        dt_s=dt_s,
        frame_step=1,
        warn_file=path,
    )


def load_scene(path: str | Path, *, dt_s: float = DEFAULT_DT_S, name: str | None = None) -> Scene:
    """Load a scene: a folder in the EWAP layout, a file in the four-column format, a Stanford
    Drone Dataset video folder (holding ``annotations.txt``; that file itself also names it) or
    an Edinburgh tracks file (its first line starts ``% Total number of trajectories``).

    ``dt_s`` is the time between consecutive annotated frames (0.4 s, 2.5 Hz, for ETH and
    UCY; SDD and Edinburgh are resampled onto it); the frame step (dataset frames per
    annotation) is the most common difference between a person's consecutive frames (SDD: 12
    video frames; Edinburgh: 1, a grid step). ``name`` defaults to the folder's name or the
    file's stem (SDD: ``SCENE_videoN``; Edinburgh: ``edinburgh_DAY``).
    Raises :class:`~deepmotion.errors.DeepMotionError` naming the file (and line) on invalid
    input, and warns (:class:`~deepmotion.errors.DeepMotionWarning`) for a map that is all
    obstacle or a scene where no person ever moves.
    """
    path = Path(path)
    if path.is_dir():
        if sdd.is_sdd_video(path):
            return _load_sdd(path, dt_s, name)
        return _load_ewap(path, dt_s, name)
    if path.is_file():
        if path.name == sdd.ANNOTATIONS:
            return _load_sdd(path.parent, dt_s, name)
        if edinburgh.looks_like_edinburgh(path):
            return _load_edinburgh(path, dt_s, name)
        return _load_four_column(path, dt_s, name)
    raise DeepMotionError(
        "scene not found; expected a folder in the EWAP layout (obsmat.txt, H.txt, optionally "
        "map.png), a four-column text file (frame person x y), an SDD video folder "
        "(annotations.txt) or an Edinburgh tracks file",
        file=path,
    )


def _is_scene_file(path: Path) -> bool:
    """A ``.txt`` file of a data folder that is a scene: four-column or Edinburgh."""
    return (
        path.suffix == FOUR_COLUMN_SUFFIX
        and path.is_file()
        and (looks_like_four_column(path) or edinburgh.looks_like_edinburgh(path))
    )


def _list(folder: Path) -> list[Path]:
    try:
        return sorted(folder.iterdir())
    except OSError as err:
        raise DeepMotionError(
            f"cannot list the folder ({err.strerror or type(err).__name__}); expected a "
            "readable scene folder or a folder of scenes",
            file=folder,
        ) from None


def scene_paths(folder: Path) -> list[Path]:
    """The scenes a data folder holds, sorted by name: its subfolders holding an obsmat.txt,
    its SDD video folders (holding an annotations.txt), its SDD scene folders expanded into
    their video folders (so an SDD root ``sdd/`` or scene ``sdd/gates/`` stands for its
    videos), and its ``.txt`` files in the four-column or the Edinburgh format (a README or
    notes file, whose first line is neither a row of numbers nor the Edinburgh header, is
    skipped)."""
    found = []
    for p in _list(folder):
        if (p / "obsmat.txt").is_file() or sdd.is_sdd_video(p):
            found.append(p)
        elif p.is_dir() and sdd.is_sdd_scene(p):
            found.extend(c for c in _list(p) if sdd.is_sdd_video(c))
        elif _is_scene_file(p):
            found.append(p)
    return found


def load_scenes(paths: list[str | Path], *, dt_s: float = DEFAULT_DT_S) -> list[Scene]:
    """Load several scenes: each path is a scene (:func:`load_scene`) or a data folder holding
    several (:func:`scene_paths`: EWAP subfolders, SDD videos, four-column and Edinburgh
    ``.txt`` files); scene names must differ."""
    scenes = []
    for path in paths:
        path = Path(path)
        if path.is_dir() and not (path / "obsmat.txt").exists() and not sdd.is_sdd_video(path):
            children = scene_paths(path)
            if children:
                scenes.extend(load_scene(c, dt_s=dt_s) for c in children)
                continue
        scenes.append(load_scene(path, dt_s=dt_s))
    names = [s.name for s in scenes]
    if len(set(names)) != len(names):
        raise DeepMotionError(f"two scenes share a name ({names}); rename one folder or file")
    return scenes
