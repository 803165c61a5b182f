from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deepmotion import DeepMotionError, load_scene
from deepmotion.data.scene import load_scenes
from tests.helpers import metric_homography, write_scene


def _tiny(folder: Path, **kwargs) -> Path:
    occ = np.zeros((40, 60), bool)
    occ[:, :3] = True
    rows = [
        (0, 1, 1.0, 1.0),
        (6, 1, 1.5, 1.0),
        (12, 1, 2.0, 1.2),
        (6, 2, 2.5, 1.5),
        (12, 2, 2.4, 1.6),
    ]
    return write_scene(folder, occ, metric_homography(0.1, 40), rows, **kwargs)


def test_tiny_scene_loads_tracks_frames_and_map(tmp_path: Path) -> None:
    scene = load_scene(_tiny(tmp_path / "tiny"))
    assert scene.people == [1, 2]
    assert scene.frame_step == 6
    assert scene.dt_s == pytest.approx(0.4)
    np.testing.assert_array_equal(scene.track(1).frames, [0, 6, 12])
    np.testing.assert_allclose(scene.track(1).xy_m[-1], [2.0, 1.2])
    ids, xy = scene.positions_at(6)
    assert sorted(ids.tolist()) == [1, 2]
    np.testing.assert_allclose(xy[np.argsort(ids)], [[1.5, 1.0], [2.5, 1.5]])
    assert scene.positions_at(999)[0].size == 0
    # world <-> pixel round trip, and the wall column is occupied
    rc = np.array([[10.0, 20.0], [3.5, 7.25]])
    np.testing.assert_allclose(
        scene.obstacle_map.world_to_pixel(scene.obstacle_map.pixel_to_world(rc)), rc
    )
    assert scene.obstacle_map.is_occupied(np.array([[0.1, 1.0], [1.0, 1.0]])).tolist() == [
        True,
        False,
    ]


def test_crlf_line_endings_load(tmp_path: Path) -> None:
    lf = load_scene(_tiny(tmp_path / "lf"))
    crlf = load_scene(_tiny(tmp_path / "crlf", newline="\r\n"))
    assert crlf.people == lf.people
    np.testing.assert_array_equal(crlf.track(2).xy_m, lf.track(2).xy_m)


def _expect_error(folder: Path, file: str, line: int | None, words: str) -> None:
    with pytest.raises(DeepMotionError) as info:
        load_scene(folder)
    err = info.value
    assert err.file is not None and err.file.endswith(file), str(err)
    assert err.line == line, str(err)
    assert words in str(err), str(err)
    assert file in str(err)


def _replace_line(path: Path, lineno: int, text: str) -> None:
    lines = path.read_text().splitlines()
    lines[lineno - 1] = text
    path.write_text("\n".join(lines) + "\n")


def test_malformed_row_names_file_and_line(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    _replace_line(folder / "obsmat.txt", 3, "12 1 2.0 0 1.2 0 0")
    _expect_error(folder, "obsmat.txt", 3, "expected 8 numbers")
    _replace_line(folder / "obsmat.txt", 3, "12 1 2.0 0 abc 0 0 0")
    _expect_error(folder, "obsmat.txt", 3, "expected 8 numbers")


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_non_finite_values_are_refused(tmp_path: Path, bad: str) -> None:
    folder = _tiny(tmp_path / "s")
    _replace_line(folder / "obsmat.txt", 2, f"6 1 {bad} 0 1.0 0 0 0")
    _expect_error(folder, "obsmat.txt", 2, "finite")


def test_duplicate_frame_id_rows_are_refused(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    _replace_line(folder / "obsmat.txt", 4, "6 1 2.5 0 1.5 0 0 0")
    _expect_error(
        folder, "obsmat.txt", 4, "duplicate row for frame 6 and person 1 (first at line 2)"
    )


def test_empty_obsmat_is_refused(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    (folder / "obsmat.txt").write_text("\n\n")
    _expect_error(folder, "obsmat.txt", None, "empty")


def test_singular_homography_is_refused(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    (folder / "H.txt").write_text("1 2 3\n2 4 6\n0 0 1\n")
    _expect_error(folder, "H.txt", None, "singular")


def test_malformed_homography_names_line(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    (folder / "H.txt").write_text("1 0 0\n0 1\n0 0 1\n")
    _expect_error(folder, "H.txt", 2, "expected 3 numbers")


def test_missing_files_are_named(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    (folder / "H.txt").unlink()
    _expect_error(folder, "H.txt", None, "a scene folder with a map.png needs it")
    (folder / "obsmat.txt").unlink()
    (folder / "map.png").unlink()
    _expect_error(folder, "obsmat.txt", None, "not found")
    with pytest.raises(DeepMotionError, match="scene not found; expected a folder in the EWAP"):
        load_scene(tmp_path / "nowhere")


def test_unreadable_map_is_refused(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    (folder / "map.png").write_bytes(b"not a png")
    _expect_error(folder, "map.png", None, "expected a PNG image")


def test_map_that_does_not_cover_the_tracks_is_refused(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    _replace_line(folder / "obsmat.txt", 5, "12 2 250.0 0 1.6 0 0 0")
    _expect_error(folder, "obsmat.txt", None, "outside the 40x60 map")


def test_load_scenes_expands_a_parent_folder(tmp_path: Path) -> None:
    _tiny(tmp_path / "root" / "a")
    _tiny(tmp_path / "root" / "b")
    scenes = load_scenes([tmp_path / "root"])
    assert [s.name for s in scenes] == ["a", "b"]


@pytest.mark.slow
def test_synthetic_scene_is_plausible(synthetic_scene) -> None:
    assert len(synthetic_scene.people) >= 30
    assert synthetic_scene.positions_on_obstacles() == 0.0
    speed = synthetic_scene.mean_speed_mps()
    assert 0.8 < speed < 1.8
    # two opposing streams: people walking +x and people walking -x
    dx = [t.xy_m[-1, 0] - t.xy_m[0, 0] for t in synthetic_scene.tracks.values()]
    assert sum(d > 5 for d in dx) >= 10 and sum(d < -5 for d in dx) >= 10


@pytest.mark.slow
def test_synthetic_scene_is_seeded(tmp_path: Path) -> None:
    from deepmotion.data.synthetic import write_synthetic_scene

    a = (write_synthetic_scene(tmp_path / "a", seed=3) / "obsmat.txt").read_bytes()
    b = (write_synthetic_scene(tmp_path / "b", seed=3) / "obsmat.txt").read_bytes()
    c = (write_synthetic_scene(tmp_path / "c", seed=4) / "obsmat.txt").read_bytes()
    assert a == b and a != c


@pytest.mark.realdata
def test_eth_sequences_load_with_the_known_counts(seq_eth, seq_hotel) -> None:
    assert len(seq_eth.people) == 360
    assert len(seq_hotel.people) == 390
    assert seq_eth.frame_step == 6 and seq_hotel.frame_step == 10
    assert seq_eth.positions_on_obstacles() < 0.005
    assert seq_hotel.positions_on_obstacles() < 0.005


@pytest.mark.realdata
def test_swapped_homography_convention_is_worse_on_seq_eth(seq_eth) -> None:
    """H maps (row, col): the swapped (col, row) reading puts more positions on obstacles."""
    from deepmotion.data.scene import ObstacleMap

    h = seq_eth.obstacle_map.homography
    swapped = ObstacleMap(occupied=seq_eth.obstacle_map.occupied.T, homography=h)
    xy = np.concatenate([t.xy_m for t in seq_eth.tracks.values()])
    assert swapped.is_occupied(xy).mean() > 0.005 > seq_eth.positions_on_obstacles()


def test_an_ewap_folder_without_map_png_has_no_map(tmp_path: Path) -> None:
    with_map = load_scene(_tiny(tmp_path / "with"))
    folder = _tiny(tmp_path / "without")
    (folder / "map.png").unlink()
    scene = load_scene(folder)
    assert with_map.has_map and not scene.has_map and scene.obstacle_map.is_empty
    assert scene.people == with_map.people and scene.frame_step == with_map.frame_step
    np.testing.assert_array_equal(scene.track(1).xy_m, with_map.track(1).xy_m)
    # The wall column of the map is free now, and the scene's box is the tracks' box.
    assert not scene.obstacle_map.is_occupied(np.array([[0.1, 1.0]])).any()
    assert len(scene.obstacle_map.boundary_discs) == 0
    lo, hi = scene.world_bounds_m()
    np.testing.assert_allclose(lo, [1.0, 1.0])
    np.testing.assert_allclose(hi, [2.5, 1.6])
    np.testing.assert_allclose(with_map.world_bounds_m()[1], [5.95, 3.95])
    # H.txt is optional without a map, but still checked when it is there.
    (folder / "H.txt").write_text("1 0 0\n0 1\n0 0 1\n")
    _expect_error(folder, "H.txt", 2, "expected 3 numbers")
    (folder / "H.txt").unlink()
    assert not load_scene(folder).has_map
