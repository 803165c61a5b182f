"""Text files that start with a UTF-8 byte-order mark (as some Windows editors write them):
found in a data folder and loaded like the same file without it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deepmotion.data.scene import load_scene, load_scenes, scene_paths

BOM = b"\xef\xbb\xbf"
FOUR = b"0 1 0 0\n10 1 1 0\n20 1 2 0\n0 2 5 5\n10 2 5 6\n"
OBSMAT = b"0 1 0 0 0 2.5 0 0\n10 1 1 0 0 2.5 0 0\n20 1 2 0 0 2.5 0 0\n"


def test_a_four_column_file_with_a_bom_in_a_data_folder_is_found_and_loads(
    tmp_path: Path,
) -> None:
    folder = tmp_path / "data"
    folder.mkdir()
    (folder / "walk.txt").write_bytes(BOM + FOUR)
    (tmp_path / "plain.txt").write_bytes(FOUR)
    assert scene_paths(folder) == [folder / "walk.txt"]
    (scene,) = load_scenes([folder])
    plain = load_scene(tmp_path / "plain.txt")
    assert scene.name == "walk" and scene.people == plain.people == [1, 2]
    for pid in scene.people:
        np.testing.assert_array_equal(scene.track(pid).xy_m, plain.track(pid).xy_m)


def test_an_obsmat_with_a_bom_loads(tmp_path: Path) -> None:
    for name, head in (("bom", BOM), ("plain", b"")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "obsmat.txt").write_bytes(head + OBSMAT)
        (tmp_path / name / "H.txt").write_bytes(head + b"1 0 0\n0 1 0\n0 0 1\n")
    scene, plain = load_scene(tmp_path / "bom"), load_scene(tmp_path / "plain")
    assert scene.people == plain.people == [1]
    np.testing.assert_array_equal(scene.track(1).velocity_mps, plain.track(1).velocity_mps)
