"""The Edinburgh Informatics Forum tracks: uneven capture frames resampled onto the 0.4 s grid
(known positions), gaps and the tracker's joins cut a track, one file one scene, bad lines."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from deepmotion import DeepMotionError, load_scene
from deepmotion.cli.main import main
from deepmotion.data.edinburgh import read_tracks
from deepmotion.data.resample import PIECE_BASE
from deepmotion.data.scene import load_scenes
from tests.helpers import write_edinburgh

PIXEL_M = 0.0247
# Uneven capture frames: steps of 1 to 4 frames (at most 0.44 s at 9 fps, never a gap).
UNEVEN = [0, 1, 2, 4, 5, 8, 9, 10, 11, 13, 17, 18, 19, 21, 22, 25, 26, 27, 30, 31, 34, 36]


def _walker(frames: list[int]) -> list[tuple[float, float, int]]:
    """Constant velocity: (100 + 3 t, 400 - 2 t) pixels at capture frame t."""
    return [(100 + 3 * t, 400 - 2 * t, t) for t in frames]


def test_uneven_frames_are_resampled_to_the_exact_positions_of_the_grid(tmp_path: Path) -> None:
    path = write_edinburgh(tmp_path / "tracks.01Jul.txt", {1: _walker([f + 5 for f in UNEVEN])})
    scene = load_scene(path)
    assert scene.name == "edinburgh_01Jul" and scene.folder == path and not scene.has_map
    assert scene.dt_s == pytest.approx(0.4) and scene.frame_step == 1
    assert scene.people == [1 * PIECE_BASE] and scene.usable_people == [PIECE_BASE]
    track = scene.track(PIECE_BASE)
    assert track.kind == "pedestrian"
    # Frames 5 to 41 at 9 fps span 0.56 s to 4.56 s: the grid steps k = 2 ... 11 (0.4 k s).
    np.testing.assert_array_equal(track.frames, np.arange(2, 12))
    t = track.frames * 0.4 * 9.0  # the grid times in capture frames
    np.testing.assert_allclose(track.xy_m[:, 0], PIXEL_M * (100 + 3 * t), atol=1e-12)
    np.testing.assert_allclose(track.xy_m[:, 1], -PIXEL_M * (400 - 2 * t), atol=1e-12)
    # 3 px right and 2 px up the image per frame at 9 fps.
    np.testing.assert_allclose(track.velocity_mps, np.tile([27 * PIXEL_M, 18 * PIXEL_M], (10, 1)))
    assert scene.person_speed_mps(PIECE_BASE) == pytest.approx(9 * PIXEL_M * np.hypot(3, 2))


def test_a_gap_longer_than_two_steps_cuts_the_track(tmp_path: Path) -> None:
    # Frames 0-10, then nothing for 10 frames (1.1 s), then 20-40.
    frames = list(range(0, 11)) + list(range(20, 41))
    scene = load_scene(write_edinburgh(tmp_path / "tracks.d.txt", {7: _walker(frames)}))
    assert scene.people == [7000, 7001]
    np.testing.assert_array_equal(scene.track(7000).frames, [0, 1, 2])  # 0, 3.6, 7.2 frames
    np.testing.assert_array_equal(scene.track(7001).frames, [6, 7, 8, 9, 10, 11])  # 21.6 ...
    grid_frames = np.concatenate([t.frames for t in scene.tracks.values()]) * 3.6
    assert not ((grid_frames > 10) & (grid_frames < 20)).any()  # nothing inside the gap
    # Bridged: a 7-frame gap (0.78 s).
    frames = list(range(0, 11)) + list(range(17, 41))
    scene = load_scene(write_edinburgh(tmp_path / "tracks.e.txt", {7: _walker(frames)}))
    assert scene.people == [7000] and len(scene.track(7000)) == 12


def test_a_repeated_frame_is_the_trackers_join_and_cuts_the_track(tmp_path: Path) -> None:
    first = [(100 + 3 * t, 400, t) for t in range(0, 20)]
    second = [(120 + 3 * t, 380, t) for t in range(19, 40)]  # frame 19 twice, 20 px apart
    path = write_edinburgh(tmp_path / "tracks.j.txt", {3: first + second})
    assert read_tracks(path).joins.tolist() == [20]
    scene = load_scene(path)
    assert scene.people == [3000, 3001]
    assert scene.track(3000).frames.tolist() == [0, 1, 2, 3, 4, 5]  # to 18 frames
    assert scene.track(3001).frames.tolist() == list(range(6, 11))  # from 21.6 frames
    np.testing.assert_allclose(scene.track(3001).xy_m[:, 1], -380 * PIXEL_M)


def test_a_fragment_shorter_than_a_step_is_dropped(tmp_path: Path) -> None:
    tracks = {1: _walker(list(range(0, 30))), 2: _walker([4, 5, 6])}  # 4-6: no grid time
    scene = load_scene(write_edinburgh(tmp_path / "tracks.f.txt", tracks))
    assert scene.people == [1000]


def test_a_folder_of_days_loads_each_file_as_a_scene_in_name_order(tmp_path: Path) -> None:
    for day in ("01Jul", "01Aug"):
        write_edinburgh(tmp_path / "ed" / f"tracks.{day}.txt", {1: _walker(UNEVEN)})
    (tmp_path / "ed" / "README.txt").write_text("Edinburgh Informatics Forum\n")
    assert [s.name for s in load_scenes([tmp_path / "ed"])] == [
        "edinburgh_01Aug",
        "edinburgh_01Jul",
    ]


GOOD = "Properties.R1=[3 0 2 400 20 25 ];"
TRACK = " TRACK.R1=[[100 200 0];[103 198 1];[106 196 2]];"
HEADER = "% Total number of trajectories in file are  1 "


@pytest.mark.parametrize(
    ("lines", "line", "message"),
    [
        (
            ["% Total number of trajectories in file are many", GOOD, TRACK],
            1,
            "expected the header",
        ),
        ([HEADER, GOOD, " TRACK.R1=[[100 200 0];[103 198];[106 196 2]];"], 3, "TRACK.RN=.*got"),
        ([HEADER, GOOD, " TRACK.R1=[[100 200 0];[103 198 1];[106 196 2]]"], 3, "TRACK.RN="),
        ([HEADER, GOOD, " TRACK.R1=[[100 2x0 0];[103 198 1];[106 196 2]];"], 3, "TRACK.RN="),
        ([HEADER, GOOD, " TRACK.R1=[];"], 3, "TRACK.RN="),
        ([HEADER, "Properties.R1=[4 0 2 400 20 25 ];", TRACK], 3, "its Properties say 4 points"),
        ([HEADER, "Properties.R1=[3 0 5 400 20 25 ];", TRACK], 3, "from 0 to 5"),
        ([HEADER, "Properties.R2=[3 0 2 400 20 25 ];", TRACK], 3, "follows Properties.R2"),
        ([HEADER, TRACK], 2, "follows no Properties line"),
        ([HEADER, GOOD, GOOD, TRACK], 3, "has no TRACK.R1 line after it"),
        ([HEADER, GOOD], 2, "has no TRACK.R1 line after it"),
        ([HEADER, "Properties.R1=[3 0 2 abc];", TRACK], 2, "Properties.RN=.*got"),
        ([HEADER, GOOD, " TRACK.R1=[[-4 200 0];[103 198 1];[106 196 2]];"], 3, "outside the 640"),
        ([HEADER, GOOD, " TRACK.R1=[[100 481 0];[103 198 1];[106 196 2]];"], 3, "outside the 640"),
        ([HEADER, GOOD, " TRACK.R1=[[100 200 0];[103 198 3];[106 196 2]];"], 3, "comes after"),
        ([HEADER, GOOD, TRACK, "x = 3;"], 4, "expected a 'Properties"),
    ],
)
def test_a_bad_line_is_named_with_the_file_and_line(
    tmp_path: Path, capsys: pytest.CaptureFixture, lines: list[str], line: int, message: str
) -> None:
    path = tmp_path / "tracks.bad.txt"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DeepMotionError, match=message) as err:
        load_scene(path)
    assert err.value.file == str(path) and err.value.line == line
    assert main(["data", "check", str(path)]) == 1
    printed = capsys.readouterr().err
    assert printed.count("\n") == 1 and "Traceback" not in printed and f"line {line}" in printed


def test_a_trajectory_count_unlike_the_headers_and_an_empty_file_are_errors(
    tmp_path: Path,
) -> None:
    path = tmp_path / "tracks.n.txt"
    path.write_text("\n".join(["% Total number of trajectories in file are 2", GOOD, TRACK]))
    with pytest.raises(DeepMotionError, match="announces 2 trajectories, the file holds 1"):
        load_scene(path)
    path.write_text("% Total number of trajectories in file are 0\n")
    with pytest.raises(DeepMotionError, match="no trajectories") as err:
        load_scene(path)
    assert err.value.file == str(path)


# ------------------------------------------------------------------ the real days


@pytest.fixture(scope="module")
def edinburgh_root() -> Path:
    root = os.environ.get("DEEPMOTION_EDINBURGH_DATA")
    if not root or not (Path(root) / "tracks.01Jul.txt").is_file():
        pytest.skip("DEEPMOTION_EDINBURGH_DATA does not point at the Edinburgh tracks")
    return Path(root)


@pytest.mark.realdata
def test_both_real_days_load_quickly_with_the_readmes_trajectories(edinburgh_root: Path) -> None:
    start = time.perf_counter()
    scenes = load_scenes([edinburgh_root])
    seconds = time.perf_counter() - start
    assert [s.name for s in scenes] == ["edinburgh_01Aug", "edinburgh_01Jul"]
    assert seconds < 20  # about 0.5 s on a 2-core machine
    for scene, stated in zip(scenes, (146, 1262), strict=True):
        found = read_tracks(scene.folder)
        assert found.header_count == stated and len(np.unique(found.ids)) == stated
        kept = {p // PIECE_BASE for p in scene.people}
        assert len(kept) == stated  # every trajectory keeps a piece on the grid
        assert len(scene.people) >= stated and scene.other_agents == []
        assert 0.5 < scene.mean_speed_mps() < 2.0
