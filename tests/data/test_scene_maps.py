"""Obstacle maps: any non-zero channel (alpha included) is an obstacle; scenes that load but
cannot mean much warn (DeepMotionWarning); homographies that reach infinity are errors."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from deepmotion import DeepMotionError, DeepMotionWarning, load_scene
from tests.data.test_scene import _tiny
from tests.helpers import metric_homography, write_scene


def _obstacles(shape: tuple[int, int]) -> np.ndarray:
    occ = np.zeros(shape, bool)
    occ[:, :3] = True
    occ[10:14, 30:34] = True
    return occ


@pytest.mark.parametrize("mode", ["RGBA", "LA", "P"])
def test_obstacles_drawn_only_in_the_alpha_channel_are_obstacles(tmp_path: Path, mode: str) -> None:
    folder = _tiny(tmp_path / "s")
    occ = _obstacles((40, 60))
    if mode == "P":  # an all-black palette: index 0 (free) transparent, 1 (obstacle) opaque
        image = Image.fromarray(occ.astype(np.uint8), mode="L").convert("P")
        image.putpalette([0, 0, 0] * 256)
        image.save(folder / "map.png", transparency=0)
    else:
        bands = 4 if mode == "RGBA" else 2
        pixels = np.zeros((40, 60, bands), np.uint8)
        pixels[..., -1] = occ * 255  # colour 0 everywhere, obstacles only in alpha
        Image.fromarray(pixels, mode=mode).save(folder / "map.png")
    np.testing.assert_array_equal(load_scene(folder).obstacle_map.occupied, occ)


def test_any_non_zero_colour_channel_is_an_obstacle(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    occ = _obstacles((40, 60))
    pixels = np.zeros((40, 60, 3), np.uint8)
    pixels[..., 0] = occ  # red 1 of 255: grey level 0 after convert("L"), still an obstacle
    Image.fromarray(pixels, mode="RGB").save(folder / "map.png")
    np.testing.assert_array_equal(load_scene(folder).obstacle_map.occupied, occ)


def test_the_eth_maps_read_as_before(ewap_root: Path) -> None:
    for seq in ("seq_eth", "seq_hotel"):
        with Image.open(ewap_root / seq / "map.png") as image:
            before = np.asarray(image.convert("L")) > 0
        np.testing.assert_array_equal(load_scene(ewap_root / seq).obstacle_map.occupied, before)


def test_an_all_obstacle_map_warns(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    Image.fromarray(np.full((40, 60), 255, np.uint8)).save(folder / "map.png")
    with pytest.warns(DeepMotionWarning, match="every pixel of the map is an obstacle") as rec:
        load_scene(folder)
    assert str(folder / "map.png") in str(rec[0].message)


def test_a_scene_where_nobody_moves_warns(tmp_path: Path) -> None:
    rows = [(f, pid, 1.0 + pid, 1.0) for pid in (1, 2) for f in (0, 6, 12)]
    folder = write_scene(tmp_path / "still", _obstacles((40, 60)), metric_homography(0.1, 40), rows)
    with pytest.warns(DeepMotionWarning, match="no person ever moves") as rec:
        load_scene(folder)
    assert str(folder / "obsmat.txt") in str(rec[0].message)


def test_an_ordinary_scene_does_not_warn(tmp_path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_scene(_tiny(tmp_path / "s"))


@pytest.mark.slow
def test_the_cli_prints_a_warning_as_one_line(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    Image.fromarray(np.full((40, 60), 255, np.uint8)).save(folder / "map.png")
    proc = subprocess.run(
        [sys.executable, "-m", "deepmotion.cli.main", "data", "check", str(folder)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0 and "s " in proc.stdout
    assert proc.stderr.splitlines() == [
        f"deepmotion: warning: {folder / 'map.png'}: every pixel of the map is an obstacle "
        "(a pixel is free only where every channel, alpha included, is 0); the LiDAR sees "
        "walls everywhere"
    ]


def _homography_with_horizon_through(world_xy: tuple[float, float]) -> np.ndarray:
    """A homography whose world -> pixel map sends ``world_xy`` to infinity (w' = 0)."""
    inverse = np.linalg.inv(metric_homography(0.1, 40))
    inverse[2] = [1.0, -world_xy[0] / world_xy[1], 0.0]
    return np.linalg.inv(inverse)


def test_a_position_on_the_homographys_horizon_is_an_error_without_numpy_warnings(
    tmp_path: Path,
) -> None:
    rows = [(0, 1, 1.0, 1.0), (6, 1, 1.5, 1.0), (12, 1, 2.0, 1.2)]
    occ = np.zeros((40, 60), bool)
    H = metric_homography(0.1, 40)
    folder = write_scene(tmp_path / "s", occ, H, rows)
    (folder / "H.txt").write_text(
        "\n".join(
            " ".join(repr(float(v)) for v in r)
            for r in _homography_with_horizon_through((1.5, 1.0))
        )
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(DeepMotionError):
            load_scene(folder)
    assert [w for w in caught if issubclass(w.category, RuntimeWarning)] == []


def test_a_map_across_the_homographys_horizon_is_refused(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    # w = 1 - row / 20 changes sign in the middle of the 40-row map.
    (folder / "H.txt").write_text("0 0.1 0\n-0.1 0 3.9\n-0.05 0 1\n")
    with pytest.raises(DeepMotionError, match="to infinity") as err:
        load_scene(folder)
    assert err.value.file == str(folder / "H.txt")
