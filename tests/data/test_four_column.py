"""The four-column format (``frame person x y``): loading, the same tracks as EWAP, bad input,
and data folders holding several scenes of both formats."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deepmotion import DeepMotionError, load_scene
from deepmotion.cli.main import main
from deepmotion.data.scene import load_scenes
from tests.helpers import write_four_column

# Person 1 walks +x with a gap (frames 0, 10, 20, 40), person 2 walks +y, person 3 is seen once.
ROWS = [
    (0, 1, 1.0, 2.0),
    (10, 1, 1.5, 2.0),
    (20, 1, 2.0, 2.25),
    (40, 1, 3.0, 2.25),
    (10, 2, 5.0, 1.0),
    (20, 2, 5.0, 1.4),
    (30, 2, 5.0, 1.9),
    (30, 3, 7.0, 7.0),
]


def _expected_velocity(frames: list[int], xy: list[tuple[float, float]]) -> np.ndarray:
    """Central differences inside, one-sided at the ends, at 0.4 s per 10 frames."""
    t = np.asarray(frames, float) * 0.04
    p = np.asarray(xy, float)
    if len(t) == 1:
        return np.zeros((1, 2))
    v = np.empty_like(p)
    v[0] = (p[1] - p[0]) / (t[1] - t[0])
    v[-1] = (p[-1] - p[-2]) / (t[-1] - t[-2])
    for i in range(1, len(t) - 1):
        v[i] = (p[i + 1] - p[i - 1]) / (t[i + 1] - t[i - 1])
    return v


def _by_person(rows: list[tuple[int, int, float, float]]) -> dict[int, tuple[list, list]]:
    out: dict[int, tuple[list, list]] = {}
    for f, p, x, y in sorted(rows, key=lambda r: (r[1], r[0])):
        out.setdefault(p, ([], []))
        out[p][0].append(f)
        out[p][1].append((x, y))
    return out


@pytest.mark.parametrize("sep", ["\t", " ", "   "])
def test_a_four_column_file_loads_tracks_frame_step_and_no_map(tmp_path: Path, sep: str) -> None:
    # Lines out of order on purpose: the loader sorts them.
    path = write_four_column(tmp_path / "walk.txt", ROWS[::-1], sep=sep)
    scene = load_scene(path)
    assert scene.name == "walk" and scene.folder == path
    assert scene.people == [1, 2, 3] and scene.usable_people == [1, 2]
    assert scene.frame_step == 10 and scene.dt_s == pytest.approx(0.4)
    assert not scene.has_map and scene.obstacle_map.is_empty
    for pid, (frames, xy) in _by_person(ROWS).items():
        track = scene.track(pid)
        np.testing.assert_array_equal(track.frames, frames)
        np.testing.assert_array_equal(track.xy_m, xy)
        np.testing.assert_allclose(track.velocity_mps, _expected_velocity(frames, xy))
    # Person 1 at 1.25 m/s along x between frames 0 and 10 (0.5 m in 0.4 s).
    np.testing.assert_allclose(scene.track(1).velocity_mps[0], [1.25, 0.0])
    ids, xy = scene.positions_at(30)
    assert sorted(ids.tolist()) == [2, 3]
    lo, hi = scene.world_bounds_m()  # no map: the box around the tracks
    np.testing.assert_allclose(lo, [1.0, 1.0])
    np.testing.assert_allclose(hi, [7.0, 7.0])
    assert scene.positions_on_obstacles() == 0.0
    with pytest.raises(DeepMotionError, match="no obstacle map"):
        scene.obstacle_map.world_bounds_m()


@pytest.mark.parametrize("with_homography", [True, False])
def test_the_same_people_written_as_ewap_give_the_same_tracks(
    tmp_path: Path, with_homography: bool
) -> None:
    four = load_scene(write_four_column(tmp_path / "walk.txt", ROWS))
    folder = tmp_path / "walk"
    folder.mkdir()
    lines = []
    for pid, (frames, xy) in _by_person(ROWS).items():
        for f, (x, y), (vx, vy) in zip(frames, xy, _expected_velocity(frames, xy), strict=True):
            lines.append(f"{f:.7e} {pid:.7e} {x!r} 0.0 {y!r} {float(vx)!r} 0.0 {float(vy)!r}")
    (folder / "obsmat.txt").write_text("\n".join(lines) + "\n")
    if with_homography:  # H.txt without map.png: read and checked, not needed
        (folder / "H.txt").write_text("0 0.1 0\n-0.1 0 4\n0 0 1\n")
    ewap = load_scene(folder)
    assert not ewap.has_map
    assert ewap.name == four.name and ewap.people == four.people
    assert ewap.frame_step == four.frame_step
    for pid in four.people:
        a, b = four.track(pid), ewap.track(pid)
        np.testing.assert_array_equal(a.frames, b.frames)
        np.testing.assert_array_equal(a.xy_m, b.xy_m)
        np.testing.assert_allclose(a.velocity_mps, b.velocity_mps, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(four.frame_table.ids, ewap.frame_table.ids)
    np.testing.assert_array_equal(four.frame_table.xy_m, ewap.frame_table.xy_m)


def _error(path: Path) -> DeepMotionError:
    with pytest.raises(DeepMotionError) as info:
        load_scene(path)
    assert "\n" not in str(info.value)
    return info.value


@pytest.mark.parametrize(
    ("line", "words"),
    [
        ("20.0\t1.5\t2.0\t2.25", "expected the person id to be an integer in [0, 2**31), got 1.5"),
        (
            "20.5\t1\t2.0\t2.25",
            "expected the frame number to be an integer in [0, 2**31), got 20.5",
        ),
        ("20\t-1\t2.0\t2.25", "expected the person id to be an integer"),
        ("10\t1\t2.0\t2.25", "duplicate row for frame 10 and person 1 (first at line 2)"),
        ("20\t1\t2.0", "expected 4 numbers (frame person x y), got 3"),
        ("20", "expected 4 numbers (frame person x y), got 1"),
        ("20 1 2.0 0 2.25 0 0 0", "got 8; is this an obsmat.txt? load its folder"),
        ("20\t1\tnan\t2.25", "expected finite numbers (4 numbers (frame person x y))"),
        ("20\t1\t2.0\tNaN", "expected finite numbers"),
        ("20\t1\tinf\t2.25", "expected finite numbers"),
        ("20\t1\t0x10\t2.25", "'0x10' is not a number"),
        ("20\t1\t2e5\t2.25", "x 200000 m is out of range"),
        ("20\tone\t2.0\t2.25", "'one' is not a number"),
    ],
)
def test_bad_rows_are_one_error_naming_file_and_line(tmp_path: Path, line: str, words: str) -> None:
    path = write_four_column(tmp_path / "bad.txt", ROWS)
    lines = path.read_text().splitlines()
    lines[2] = line  # line 3 (the third row of person 1 is replaced)
    path.write_text("\n".join(lines) + "\n")
    err = _error(path)
    assert err.file == str(path) and err.line == 3, str(err)
    assert words in str(err), str(err)
    assert f"{path}, line 3: " in str(err)


def test_an_empty_file_and_a_file_without_tracks_are_refused(tmp_path: Path) -> None:
    empty = tmp_path / "empty.txt"
    empty.write_text("\n \n")
    err = _error(empty)
    assert err.file == str(empty) and "the file is empty" in str(err)
    single = write_four_column(tmp_path / "single.txt", [(0, 1, 1.0, 1.0), (0, 2, 2.0, 2.0)])
    assert "no person has two annotated frames" in str(_error(single))
    binary = tmp_path / "binary.txt"
    binary.write_bytes(b"\xff\xfe\x00")
    assert "not a text file" in str(_error(binary))


def test_the_cli_names_the_line_in_one_error(tmp_path: Path, capsys) -> None:
    path = write_four_column(tmp_path / "bad.txt", ROWS)
    path.write_text(path.read_text() + "50\t1.5\t1.0\t1.0\n")
    assert main(["data", "check", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"{path}, line 9: expected the person id" in err


def test_load_scenes_finds_ewap_folders_and_four_column_files(tmp_path: Path) -> None:
    root = tmp_path / "root"
    write_four_column(root / "walk.txt", ROWS)
    write_four_column(
        root / "crowd.txt", [(f, p, 0.5 * p, 0.1 * f) for f in (0, 10) for p in (1, 2)]
    )
    ewap = root / "corridor"
    ewap.mkdir()
    (ewap / "obsmat.txt").write_text("0 1 1.0 0 1.0 0 0 0\n10 1 2.0 0 1.0 0 0 0\n")
    (root / "README.txt").write_text("Two scenes in the four-column format\nand one EWAP folder.\n")
    (root / "notes").mkdir()  # neither a scene folder nor a .txt file: ignored
    (root / "data.csv").write_text("1 2 3 4\n")  # not .txt: ignored
    scenes = load_scenes([root])
    assert [s.name for s in scenes] == ["corridor", "crowd", "walk"]
    assert [s.has_map for s in scenes] == [False, False, False]
    # A path to one file or one scene folder loads just that scene, next to others.
    both = load_scenes([root / "walk.txt", ewap])
    assert [s.name for s in both] == ["walk", "corridor"]
    # A broken four-column file in a data folder is an error, not silently skipped.
    (root / "broken.txt").write_text("0 1 1.0\n")
    with pytest.raises(DeepMotionError, match="expected 4 numbers") as info:
        load_scenes([root])
    assert info.value.file == str(root / "broken.txt") and info.value.line == 1


def test_two_scenes_of_the_same_name_are_refused(tmp_path: Path) -> None:
    write_four_column(tmp_path / "a" / "walk.txt", ROWS)
    write_four_column(tmp_path / "b" / "walk.txt", ROWS)
    with pytest.raises(DeepMotionError, match="two scenes share a name"):
        load_scenes([tmp_path / "a", tmp_path / "b"])


@pytest.mark.realdata
def test_the_ucy_scenes_load(zara01, students001) -> None:
    assert len(zara01.people) == 148 and len(students001.people) == 415
    assert zara01.frame_step == 10 and students001.frame_step == 10
    assert not zara01.has_map and not students001.has_map
    assert len(zara01.usable_people) == 148 and len(students001.usable_people) == 415
    # students001 is a dense crowd: dozens of people at once.
    present = (students001.frame_table.ids >= 0).sum(axis=1)
    assert present.max() > 50
    assert 0.5 < students001.mean_speed_mps() < 1.0 < zara01.mean_speed_mps() < 1.5
    # Velocities from positions: person 1 of students001 between its first two positions.
    track = students001.track(students001.people[0])
    step_s = (track.frames[1] - track.frames[0]) / 10 * 0.4
    np.testing.assert_allclose(track.velocity_mps[0], (track.xy_m[1] - track.xy_m[0]) / step_s)


@pytest.mark.realdata
def test_the_ucy_folder_loads_both_scenes_and_skips_its_readme(ucy_root: Path) -> None:
    scenes = load_scenes([ucy_root])
    assert [s.name for s in scenes] == ["students001", "zara01"]
