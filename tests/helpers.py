"""Small scene builders for tests (EWAP-layout folders with chosen geometry, four-column
files), a comparison helper for results written twice and one for numbers against a golden
file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image


def write_scene(
    folder: Path,
    occupied: np.ndarray | None,
    homography: np.ndarray,
    rows: list[tuple[int, int, float, float]],
    *,
    newline: str = "\n",
) -> Path:
    """Write obsmat.txt (frame, id, x, y; velocities 0), H.txt and map.png (none if
    ``occupied`` is None: a scene without a map)."""
    folder.mkdir(parents=True, exist_ok=True)
    lines = []
    for frame, pid, x, y in rows:
        lines.append(f"{frame} {pid} {float(x)!r} 0 {float(y)!r} 0 0 0")
    (folder / "obsmat.txt").write_bytes((newline.join(lines) + newline).encode())
    (folder / "H.txt").write_text(
        "\n".join(" ".join(repr(float(v)) for v in r) for r in homography)
    )
    if occupied is not None:
        Image.fromarray(occupied.astype(np.uint8) * 255).save(folder / "map.png")
    return folder


def write_four_column(
    path: Path, rows: list[tuple[int, int, float, float]], *, sep: str = "\t"
) -> Path:
    """Write ``frame person x y`` rows as a four-column file, frames and ids as floats
    (``10.0``), the way the Social-GAN and Trajectron++ copies of ETH/UCY are written."""
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "".join(
        sep.join([f"{float(f)!r}", f"{float(p)!r}", f"{float(x)!r}", f"{float(y)!r}"]) + "\n"
        for f, p, x, y in rows
    )
    path.write_text(text)
    return path


def metric_homography(pixel_m: float, rows: int) -> np.ndarray:
    """x = col * pixel_m, y = (rows - 1 - row) * pixel_m."""
    return np.array([[0.0, pixel_m, 0.0], [-pixel_m, 0.0, (rows - 1) * pixel_m], [0.0, 0.0, 1.0]])


def rotation_about_origin(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# The fields of results and metrics files that depend on the machine's speed.
TIMINGS = ("seconds", "train_seconds", "time_s", "train_time_s")


def without_timings(obj: object) -> object:
    """``obj`` (parsed JSON) without its timing fields, for comparing two runs."""
    if isinstance(obj, dict):
        return {k: without_timings(v) for k, v in obj.items() if k not in TIMINGS}
    if isinstance(obj, list):
        return [without_timings(v) for v in obj]
    return obj


def assert_same_numbers(
    actual: object, expected: object, *, rel: float = 1e-12, at: str = ""
) -> None:
    """``actual`` equals ``expected`` (nested dicts and lists from JSON): the same keys, ints,
    strings and None exactly, floats within ``rel`` relative (the last digits of a sum move
    with the numpy build, e.g. its summation order; 1e-12 is far below any figure we report)."""
    if isinstance(expected, dict):
        assert isinstance(actual, dict) and sorted(actual) == sorted(expected), at
        for key in expected:
            assert_same_numbers(actual[key], expected[key], rel=rel, at=f"{at}.{key}")
    elif isinstance(expected, list):
        assert isinstance(actual, list) and len(actual) == len(expected), at
        for i, (a, e) in enumerate(zip(actual, expected, strict=True)):
            assert_same_numbers(a, e, rel=rel, at=f"{at}[{i}]")
    elif isinstance(expected, float) and not isinstance(actual, bool):
        assert isinstance(actual, int | float), at
        assert actual == pytest.approx(expected, rel=rel, abs=1e-300), at
    else:
        assert actual == expected and type(actual) is type(expected), at


# One SDD row: track_id, xmin, ymin, xmax, ymax, frame, lost, occluded, generated, label.
SddRow = tuple[int, int, int, int, int, int, int, int, int, str]


def write_sdd_video(
    root: Path, scene: str, video: str, rows: list[SddRow], scale_m: float | None = 0.05
) -> Path:
    """Write ``root/scene/video/annotations.txt`` in the Stanford Drone Dataset's format and
    add the video's metres per pixel to ``root/estimated_scales.yaml`` (none if
    ``scale_m`` is None); returns the video folder."""
    folder = root / scene / video
    folder.mkdir(parents=True, exist_ok=True)
    lines = [" ".join(str(v) for v in r[:9]) + f' "{r[9]}"' for r in rows]
    (folder / "annotations.txt").write_text("".join(line + "\n" for line in lines))
    yaml = root / "estimated_scales.yaml"
    text = yaml.read_text() if yaml.exists() else ""
    if scale_m is not None:
        text += f"{scene}:\n   {video}:\n      scale: {scale_m!r}\n      certainty: 1.0\n\n"
    yaml.write_text(text)
    return folder


def sdd_walk(
    track: int,
    frames: range,
    start_px: tuple[float, float],
    step_px: tuple[float, float],
    *,
    label: str = "Pedestrian",
    lost: set[int] | None = None,
    half_px: int = 10,
) -> list[SddRow]:
    """A box of half-size ``half_px`` whose centre moves ``step_px`` pixels per frame from
    ``start_px`` at ``frames[0]``; frames in ``lost`` are written as lost (lost=1)."""
    rows = []
    for f in frames:
        cx = start_px[0] + step_px[0] * (f - frames[0])
        cy = start_px[1] + step_px[1] * (f - frames[0])
        box = (round(cx - half_px), round(cy - half_px), round(cx + half_px), round(cy + half_px))
        gone = int(lost is not None and f in lost)
        rows.append((track, *box, f, gone, 0, int(f % 10 != 0), label))
    return rows


def write_edinburgh(path: Path, tracks: dict[int, list[tuple[float, float, int]]]) -> Path:
    """Write an Edinburgh Informatics Forum tracks file: the header, then per trajectory its
    Properties line (points, start and end frame, then made-up size numbers) and its TRACK
    line of ``[x y t]`` points."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [f"% Total number of trajectories in file are  {len(tracks)} ", ""]
    for tid, points in tracks.items():
        props = [len(points), points[0][2], points[-1][2], 400.5, 20.0, 25.0]
        lines.append(f"Properties.R{tid}=[{' '.join(f'{v:g}' for v in props)} ];")
        body = ";".join(f"[{x:g} {y:g} {t}]" for x, y, t in points)
        lines.append(f" TRACK.R{tid}=[{body}];")
    path.write_text("\n".join(lines) + "\n")
    return path


def one_line_error(capsys: pytest.CaptureFixture, *words: str) -> str:
    """The command's stderr: one ``deepmotion: error:`` line, no traceback, holding ``words``."""
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert err.startswith("deepmotion: error: "), err
    for word in words:
        assert word in err, err
    return err
