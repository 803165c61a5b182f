"""One velocity rule for every format (a four-column track that jumps is refused like an
obsmat velocity out of range, naming the line), and a map.png that is not a PNG is refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from deepmotion import DeepMotionError, load_scene
from deepmotion.cli.main import main
from deepmotion.data.parsing import MAX_ABS_VELOCITY_MPS
from tests.helpers import metric_homography, write_scene


def test_a_four_column_track_that_teleports_is_refused_naming_the_line(tmp_path: Path) -> None:
    path = tmp_path / "jump.txt"
    # person 2 walks; person 1 jumps 70 km in 0.4 s at line 4 (175 km/s), then comes back
    path.write_text(
        "0 2 5 5\n0 1 0 0\n10 1 0.5 0\n20 1 70000 0\n30 1 1.5 0\n10 2 5 5.5\n20 2 5 6\n"
    )
    with pytest.raises(DeepMotionError) as info:
        load_scene(path)
    err = info.value
    # the first line (in the file) whose velocity, taken from lines 2 and 4, is out of range
    assert err.file == str(path) and err.line == 3
    assert "v_x 87500 m/s of person 1 at frame 10" in str(err)
    assert "positions at lines 2 and 4" in str(err)
    assert f"expected |v_x| <= {MAX_ABS_VELOCITY_MPS:g} m/s" in str(err)


def test_the_same_bound_holds_for_obsmat_and_four_column_velocities(tmp_path: Path) -> None:
    # 99 m/s passes in both formats, 101 m/s fails in both (one step of 0.4 s per 10 frames)
    for speed, ok in ((99.0, True), (101.0, False)):
        four = tmp_path / f"walk{speed:g}.txt"
        four.write_text(f"0 1 0 0\n10 1 {speed * 0.4!r} 0\n")
        obsmat = tmp_path / f"ewap{speed:g}"
        obsmat.mkdir()
        (obsmat / "obsmat.txt").write_text(
            f"0 1 0 0 0 {speed!r} 0 0\n10 1 {speed * 0.4!r} 0 0 {speed!r} 0 0\n"
        )
        for path in (four, obsmat):
            if ok:
                assert load_scene(path).people == [1]
            else:
                with pytest.raises(DeepMotionError, match=r"v_x 101 m/s.*expected \|v_x\| <= 100"):
                    load_scene(path)


def _scene_with_map(folder: Path, fmt: str) -> Path:
    occupied = np.zeros((40, 40), bool)
    occupied[10:20, 10:20] = True
    write_scene(folder, occupied, metric_homography(0.1, 40), [(0, 1, 0.5, 0.5), (10, 1, 1, 1)])
    rgb = np.repeat((occupied * 255).astype(np.uint8)[:, :, None], 3, axis=2)
    Image.fromarray(rgb).save(folder / "map.png", format=fmt)
    return folder


@pytest.mark.parametrize("fmt", ["JPEG", "BMP", "GIF"])
def test_a_map_png_that_is_not_a_png_is_refused(tmp_path: Path, fmt: str, capsys) -> None:
    folder = _scene_with_map(tmp_path / "scene", fmt)
    with pytest.raises(DeepMotionError) as info:
        load_scene(folder)
    assert info.value.file == str(folder / "map.png")
    assert f"expected a PNG image of the obstacle map, got a {fmt} file" in str(info.value)
    assert main(["data", "check", str(folder)]) != 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "save the map as a PNG" in err


def test_a_real_png_map_still_loads(tmp_path: Path) -> None:
    scene = load_scene(_scene_with_map(tmp_path / "scene", "PNG"))
    assert scene.obstacle_map.occupied.sum() == 100
