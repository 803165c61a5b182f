"""The EWAP layout (ETH BIWI Walking Pedestrians): the files of a scene folder, read and checked.

A scene folder holds

* ``obsmat.txt``: rows ``frame id pos_x pos_z pos_y v_x v_z v_y`` (metres, m/s; z unused),
* ``H.txt``: the 3x3 homography; ``H @ [row, col, 1]`` gives world ``(x, y, w)``, divide by ``w``,
* optionally ``map.png``: the static obstacle map: a pixel is an obstacle where any channel,
  alpha included, is non-zero (:func:`occupancy`). Without it the scene has no static
  obstacles (and then ``H.txt``, which only places the map, is optional too),
* optionally ``destinations.txt`` (rows ``x y``) and ``groups.txt`` (rows of person ids).

Any folder in that layout loads; nothing here knows the ETH or UCY sequences by name.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from deepmotion.data.obstacles import ObstacleMap, boundary_pixels, check_wall_discs
from deepmotion.data.parsing import (
    MAX_ABS_POSITION_M,
    MAX_ABS_VELOCITY_MPS,
    cannot_read,
    check_bound,
    check_id,
    check_is_file,
    check_new_row,
    frame_and_person,
    parse_numbers,
    read_lines,
    sort_by_person,
)
from deepmotion.errors import DeepMotionError

OBSMAT_COLUMNS = "frame id pos_x pos_z pos_y v_x v_z v_y"
# The columns of the table read_obsmat returns (positions in metres, velocities in m/s).
ANNOTATION_COLUMNS = ("frame", "person", "x", "y", "v_x", "v_y")
# A position may lie this many pixels outside the map image and still count as covered:
# the ETH annotations were clicked on pixel centres, and one of seq_hotel's lies just past the
# last column.
MAP_COVER_TOLERANCE_PX = 1.5
# The largest obstacle map read, in pixels (the ETH maps have about 0.4 million).
MAX_MAP_PIXELS = 25_000_000


def read_homography(path: Path) -> np.ndarray:
    rows = []
    for lineno, line in enumerate(read_lines(path), start=1):
        if not line.strip():
            continue
        values = parse_numbers(path, lineno, line, "3 numbers per row of the 3x3 homography")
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


def read_obsmat(path: Path) -> np.ndarray:
    """Parse ``obsmat.txt``, checking every row: a table (N, 6) of ``frame, person id, x, y,
    v_x, v_y`` (metres, m/s) sorted by person, then frame (:data:`ANNOTATION_COLUMNS`)."""
    rows: list[tuple[int, int, float, float, float, float]] = []
    seen: dict[tuple[int, int], int] = {}
    for lineno, line in enumerate(read_lines(path), start=1):
        if not line.strip():
            continue
        values = parse_numbers(path, lineno, line, f"8 numbers ({OBSMAT_COLUMNS})")
        if len(values) != 8:
            raise DeepMotionError(
                f"expected 8 numbers ({OBSMAT_COLUMNS}), got {len(values)}", file=path, line=lineno
            )
        key = frame_and_person(values[0], values[1], path, lineno)
        for column, index in (("pos_x", 2), ("pos_y", 4)):
            check_bound(values[index], MAX_ABS_POSITION_M, column, "m", path, lineno)
        for column, index in (("v_x", 5), ("v_y", 7)):
            check_bound(values[index], MAX_ABS_VELOCITY_MPS, column, "m/s", path, lineno)
        check_new_row(key, seen, path, lineno)
        rows.append((key[0], key[1], values[2], values[4], values[5], values[7]))
    if not rows:
        raise DeepMotionError(f"the file is empty; expected rows of '{OBSMAT_COLUMNS}'", file=path)
    return sort_by_person(np.array(rows, dtype=np.float64))


def read_map(path: Path) -> np.ndarray:
    """The obstacle map: True where a pixel is an obstacle. At most :data:`MAX_MAP_PIXELS`
    pixels and :data:`~deepmotion.data.obstacles.MAX_WALL_DISCS` wall discs."""
    check_is_file(path)
    too_big = (
        f"expected a map of at most {MAX_MAP_PIXELS:,} pixels (MAX_MAP_PIXELS, e.g. 5000 x 5000)"
    )
    try:
        with warnings.catch_warnings():
            # PIL warns above its own limit (89 megapixels); ours is lower and refused below.
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            image = Image.open(path)
        with image:
            if image.format != "PNG":  # a JPEG's compression noise would become obstacles
                raise DeepMotionError(
                    f"expected a PNG image of the obstacle map, got a {image.format or 'unknown'} "
                    "file named .png (a lossy format turns its compression noise into "
                    "obstacles); save the map as a PNG",
                    file=path,
                )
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
            raise cannot_read(path, err) from None
        raise DeepMotionError(
            f"expected a PNG image of the obstacle map ({err})", file=path
        ) from None
    except (ValueError, SyntaxError) as err:  # PIL's reports of some broken files
        raise DeepMotionError(
            f"expected a PNG image of the obstacle map ({err})", file=path
        ) from None
    if occupied.ndim != 2 or occupied.size == 0:
        raise DeepMotionError("expected a non-empty 2-D obstacle image", file=path)
    check_wall_discs(int(boundary_pixels(occupied).sum()), str(path))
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
    for lineno, line in enumerate(read_lines(path), start=1):
        if not line.strip():
            continue
        values = parse_numbers(path, lineno, line, "2 numbers (x y) per destination")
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
    for lineno, line in enumerate(read_lines(path), start=1):
        if not line.strip():
            continue
        values = parse_numbers(path, lineno, line, "person ids separated by spaces")
        groups.append(tuple(check_id(v, "a person id", path, lineno) for v in values))
    return tuple(groups)


def check_map_in_front(obstacle_map: ObstacleMap, path: Path) -> None:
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


def check_map_covers(table: np.ndarray, obstacle_map: ObstacleMap, obsmat: Path) -> None:
    """Every annotated position of ``table`` (rows ``frame, id, x, y, ...``, sorted by person,
    then frame) must lie on the map image, give or take :data:`MAP_COVER_TOLERANCE_PX`."""
    rows, cols = obstacle_map.shape_px
    tol = MAP_COVER_TOLERANCE_PX
    with np.errstate(divide="ignore", invalid="ignore"):  # a point on H's horizon: inf
        rc = obstacle_map.world_to_pixel(table[:, 2:4])
    bad = (
        ~np.isfinite(rc).all(axis=1)
        | (rc[:, 0] < -tol)
        | (rc[:, 0] > rows - 1 + tol)
        | (rc[:, 1] < -tol)
        | (rc[:, 1] > cols - 1 + tol)
    )
    if bad.any():
        i = int(np.argmax(bad))
        frame, pid, x, y = table[i, :4]
        raise DeepMotionError(
            f"person {int(pid)} at frame {int(frame)} stands at ({x:.2f}, {y:.2f}) m, which "
            f"maps to pixel (row {rc[i, 0]:.1f}, col {rc[i, 1]:.1f}) outside the {rows}x{cols} "
            "map; expected map.png and H.txt to cover every annotated position",
            file=obsmat,
        )
