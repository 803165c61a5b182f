"""The Stanford Drone Dataset's video folders: pixel boxes to metres, lost rows, the 0.4 s grid
without bridging gaps, agent kinds, the scales file, folders of videos, and bad lines."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from deepmotion import DeepMotionError, load_scene
from deepmotion.cli.main import main
from deepmotion.data import sdd
from deepmotion.data.resample import PIECE_BASE
from deepmotion.data.scene import load_scenes, scene_paths
from tests.helpers import sdd_walk, write_sdd_video

SCALE = 0.05  # metres per pixel


def _one_walker(tmp_path: Path, rows=None, **kw) -> Path:
    rows = rows if rows is not None else sdd_walk(0, range(0, 61), (100, 200), (2, -1))
    return write_sdd_video(tmp_path / "sdd", "gates", "video2", rows, **kw)


def test_pixel_boxes_give_known_metres_on_the_grid(tmp_path: Path) -> None:
    # Centre (100, 200) px moving (+2, -1) px per frame: at frame f, (100 + 2f, 200 - f) px.
    video = _one_walker(tmp_path)
    scene = load_scene(video)
    assert scene.name == "gates_video2" and scene.folder == video
    assert scene.dt_s == pytest.approx(0.4) and scene.frame_step == 12 and not scene.has_map
    assert scene.people == [0] and scene.other_agents == [] and scene.usable_people == [0]
    track = scene.track(0)
    assert track.kind == "pedestrian"
    np.testing.assert_array_equal(track.frames, [0, 12, 24, 36, 48, 60])
    f = track.frames.astype(float)
    # World x = 0.05 * cx, y = -0.05 * cy (image y flipped: y up).
    np.testing.assert_allclose(track.xy_m[:, 0], SCALE * (100 + 2 * f))
    np.testing.assert_allclose(track.xy_m[:, 1], -SCALE * (200 - f))
    # 2 px/frame right and 1 px/frame up the image: (0.1, 0.05) m per frame at 30 fps.
    np.testing.assert_allclose(track.velocity_mps, np.tile([3.0, 1.5], (6, 1)))
    assert scene.duration_s == pytest.approx(2.0)


def test_lost_rows_are_dropped(tmp_path: Path) -> None:
    # Lost for frames 0-17 (with a box far away, which must not appear), then seen to 60.
    rows = sdd_walk(0, range(0, 61), (100, 200), (2, 0), lost=set(range(18)))
    rows = [(r[0], 900, 900, 920, 920, *r[5:]) if r[6] else r for r in rows]
    scene = load_scene(_one_walker(tmp_path, rows))
    track = scene.track(0)
    np.testing.assert_array_equal(track.frames, [24, 36, 48, 60])
    np.testing.assert_allclose(track.xy_m[:, 0], SCALE * (100 + 2 * track.frames))
    assert (track.xy_m[:, 0] < 20).all()  # no position from the lost rows' box at 905 px


def test_a_gap_longer_than_two_steps_is_never_bridged(tmp_path: Path) -> None:
    # Seen at frames 0-30, lost 31-69, seen 70-130: a 40-frame (1.33 s) gap cuts the track.
    lost = set(range(31, 70))
    rows = sdd_walk(0, range(0, 131), (100, 200), (1, 0), lost=lost)
    scene = load_scene(_one_walker(tmp_path, rows))
    assert scene.people == [0, 1]  # pieces 0 and 1 of track 0 (id = track * 1000 + piece)
    np.testing.assert_array_equal(scene.track(0).frames, [0, 12, 24])
    np.testing.assert_array_equal(scene.track(1).frames, [72, 84, 96, 108, 120])
    everyone = np.concatenate([t.frames for t in scene.tracks.values()])
    assert not ((everyone > 30) & (everyone < 70)).any()  # nothing made up inside the gap
    for t in scene.tracks.values():
        np.testing.assert_allclose(t.xy_m[:, 0], SCALE * (100 + t.frames))


def test_a_gap_of_up_to_two_steps_is_interpolated_linearly(tmp_path: Path) -> None:
    # Seen to frame 30, lost 31-53 (a 24-frame gap, 0.8 s), seen from 54 on at a jump of 46 px.
    rows = sdd_walk(0, range(0, 31), (100, 200), (1, 0))
    rows += sdd_walk(0, range(31, 54), (50, 50), (0, 0), lost=set(range(31, 54)))
    rows += sdd_walk(0, range(54, 100), (176, 200), (1, 0))
    scene = load_scene(_one_walker(tmp_path, rows))
    assert scene.people == [0]
    track = scene.track(0)
    np.testing.assert_array_equal(track.frames, [0, 12, 24, 36, 48, 60, 72, 84, 96])
    # Frames 36 and 48 lie between the samples at 30 (130 px) and 54 (176 px).
    expected_px = np.interp(track.frames, [0, 30, 54, 99], [100, 130, 176, 221])
    np.testing.assert_allclose(track.xy_m[:, 0], SCALE * expected_px)


def test_a_piece_too_short_for_a_grid_time_is_dropped_and_one_grid_time_kept(
    tmp_path: Path,
) -> None:
    rows = sdd_walk(0, range(0, 61), (100, 200), (1, 0))
    rows += sdd_walk(1, range(13, 23), (300, 300), (1, 0))  # between grid frames 12 and 24
    rows += sdd_walk(2, range(20, 30), (400, 300), (1, 0))  # holds grid frame 24 only
    scene = load_scene(_one_walker(tmp_path, rows))
    assert scene.people == [0, 2000]
    assert len(scene.track(2000)) == 1 and scene.usable_people == [0]


def test_labels_give_kinds_and_only_pedestrians_are_people(tmp_path: Path) -> None:
    rows = sdd_walk(0, range(0, 61), (100, 200), (2, 0))
    for i, label in enumerate(["Biker", "Skater", "Cart", "Car", "Bus"], start=1):
        rows += sdd_walk(i, range(0, 61), (100, 300 + 40 * i), (5, 0), label=label)
    scene = load_scene(_one_walker(tmp_path, rows))
    assert scene.people == [0] and scene.usable_people == [0]
    assert scene.other_agents == [1000, 2000, 3000, 4000, 5000]
    assert scene.agents == [0, 1000, 2000, 3000, 4000, 5000]
    assert [scene.track(p).kind for p in scene.other_agents] == [
        "biker",
        "skater",
        "cart",
        "car",
        "bus",
    ]
    assert scene.agent_counts() == dict.fromkeys(
        ("pedestrian", "biker", "skater", "cart", "car", "bus"), 1
    )
    ids, _ = scene.positions_at(24)
    assert sorted(ids.tolist()) == scene.agents  # every agent is in the frame table
    assert scene.mean_speed_mps() == pytest.approx(3.0)  # the pedestrian's, not the bikes'


def test_generated_and_occluded_rows_are_kept(tmp_path: Path) -> None:
    rows = [(r[0], *r[1:7], 1, 1, r[9]) for r in sdd_walk(0, range(0, 25), (100, 200), (1, 0))]
    track = load_scene(_one_walker(tmp_path, rows)).track(0)
    np.testing.assert_array_equal(track.frames, [0, 12, 24])


def test_an_sdd_root_and_a_scene_folder_stand_for_their_videos(tmp_path: Path) -> None:
    root = tmp_path / "sdd"
    walk = sdd_walk(0, range(0, 61), (100, 200), (2, 0))
    for scene, video in [("gates", "video2"), ("gates", "video10"), ("quad", "video0")]:
        write_sdd_video(root, scene, video, walk)
    (root / "README.txt").write_text("Stanford Drone Dataset\n")
    names = [s.name for s in load_scenes([root])]
    assert names == ["gates_video10", "gates_video2", "quad_video0"]  # name order
    assert [s.name for s in load_scenes([root / "gates"])] == ["gates_video10", "gates_video2"]
    assert scene_paths(root)[0] == root / "gates" / "video10"
    assert load_scene(root / "quad" / "video0" / "annotations.txt").name == "quad_video0"


def test_a_video_without_a_scale_is_an_error_naming_the_scales_file(tmp_path: Path) -> None:
    write_sdd_video(tmp_path / "sdd", "gates", "video2", sdd_walk(0, range(30), (9, 9), (1, 0)))
    video = write_sdd_video(
        tmp_path / "sdd", "gates", "video3", sdd_walk(0, range(30), (9, 9), (1, 0)), scale_m=None
    )
    with pytest.raises(DeepMotionError, match="no scale for gates: video3") as err:
        load_scene(video)
    assert err.value.file == str(tmp_path / "sdd" / "estimated_scales.yaml")
    (tmp_path / "sdd" / "estimated_scales.yaml").unlink()
    with pytest.raises(DeepMotionError, match="two levels above") as err:
        load_scene(video)
    assert err.value.file == str(tmp_path / "sdd" / "estimated_scales.yaml")


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        ("gates:\n   video2:\n      scale: -0.05\n", 3, "expected the scale"),
        ("gates:\n   video2:\n      scale: abc\n", 3, "expected the scale"),
        ("gates:\n   video2:\n      scale: 0.05\n      scale: 0.06\n", 4, "appears twice"),
        ("gates:\n   video2: {scale: 0.05}\n", 2, "expected the shape"),
        ("   video2:\n      scale: 0.05\n", 1, "expected the shape"),
        ("gates:\n   video2:\n      scale: 0.05\n   video2:\n", 4, "appears twice"),
    ],
)
def test_a_bad_scales_file_is_named_with_its_line(
    tmp_path: Path, text: str, line: int, message: str
) -> None:
    video = _one_walker(tmp_path, scale_m=None)
    (tmp_path / "sdd" / "estimated_scales.yaml").write_text(text)
    with pytest.raises(DeepMotionError, match=message) as err:
        load_scene(video)
    assert err.value.file == str(tmp_path / "sdd" / "estimated_scales.yaml")
    assert err.value.line == line


GOOD = '0 90 190 110 210 0 0 0 0 "Pedestrian"'
NEXT = '0 91 190 111 210 1 0 0 1 "Pedestrian"'


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ('0 90 190 110 210 2 0 0 "Pedestrian"', "expected 10 columns"),
        ('0 90 190 110 210 2 0 0 1 "Pedestrian" 7', "expected 10 columns"),
        ('0 90 19x 110 210 2 0 0 1 "Pedestrian"', "expected ymin to be an integer"),
        ('0 90 190.5 110 210 2 0 0 1 "Pedestrian"', "expected ymin to be an integer, got 190.5"),
        ('0 -90 190 110 210 2 0 0 1 "Pedestrian"', "xmin -90 is negative"),
        ('0 90 190 110 210 2 3 0 1 "Pedestrian"', "expected lost to be 0 or 1"),
        ('0 90 190 110 210 2 0 0 1 "Unicycle"', "unknown label '\"Unicycle\"'"),
        ("0 90 190 110 210 2 0 0 1 Pedestrian", "unknown label"),
        ('0 90 190 110 99999 2 0 0 1 "Pedestrian"', "pixel coordinate is out of range"),
        ('0 120 190 110 210 2 0 0 1 "Pedestrian"', "corners are swapped"),
        ('0 91 190 111 210 1 0 0 1 "Pedestrian"', "duplicate row for track 0 at frame 1"),
        ('0 91 190 111 210 2 0 0 1 "Biker"', "changes its label"),
    ],
)
def test_a_bad_line_is_named_with_the_file_and_line(
    tmp_path: Path, capsys: pytest.CaptureFixture, bad: str, message: str
) -> None:
    video = _one_walker(tmp_path)
    path = video / "annotations.txt"
    path.write_text(f"{GOOD}\n\n{NEXT}\n{bad}\n{GOOD.replace(' 0 0 0 0 ', ' 9 0 0 0 ')}\n")
    with pytest.raises(DeepMotionError, match=message) as err:
        load_scene(video)
    assert err.value.file == str(path) and err.value.line == 4
    assert main(["data", "check", str(video)]) == 1
    printed = capsys.readouterr().err
    assert printed.count("\n") == 1 and "Traceback" not in printed and "line 4" in printed


def test_an_empty_annotations_file_is_an_error(tmp_path: Path) -> None:
    video = _one_walker(tmp_path)
    (video / "annotations.txt").write_text("\n")
    with pytest.raises(DeepMotionError, match="the file is empty") as err:
        load_scene(video)
    assert err.value.file == str(video / "annotations.txt")


def test_crlf_line_endings_load(tmp_path: Path) -> None:
    video = _one_walker(tmp_path)
    path = video / "annotations.txt"
    path.write_bytes(path.read_bytes().replace(b"\n", b"\r\n"))
    assert load_scene(video).track(0).frames.tolist() == [0, 12, 24, 36, 48, 60]


# ------------------------------------------------------------------ the real videos

# Pedestrian tracks per video and in all, from the dataset's README.txt (those it states).
README_PEDESTRIANS = {"hyang_video9": 5, "gates_video2": 56}
README_ALL = 617


@pytest.fixture(scope="module")
def sdd_root() -> Path:
    root = os.environ.get("DEEPMOTION_SDD_DATA")
    if not root or not (Path(root) / "estimated_scales.yaml").is_file():
        pytest.skip("DEEPMOTION_SDD_DATA does not point at the Stanford Drone Dataset")
    return Path(root)


@pytest.mark.realdata
def test_every_real_video_loads_quickly_with_the_readmes_pedestrians(sdd_root: Path) -> None:
    start = time.perf_counter()
    scenes = load_scenes([sdd_root])
    seconds = time.perf_counter() - start
    assert len(scenes) == 23 and seconds < 30  # about 2 s on a 2-core machine
    in_files = {}
    for video in scene_paths(sdd_root):
        rows = sdd.read_annotations(video / sdd.ANNOTATIONS)
        in_files[sdd.scene_name(video)] = sum(k == "pedestrian" for k in rows.kinds.values())
    assert sum(in_files.values()) == README_ALL
    for name, count in README_PEDESTRIANS.items():
        assert in_files[name] == count
    by_name = {s.name: s for s in scenes}
    for name, scene in by_name.items():
        kept = {p // PIECE_BASE for p in scene.people}
        assert 0 < len(kept) <= in_files[name]
        assert all(scene.track(p).kind == "pedestrian" for p in scene.usable_people)
        assert scene.frame_step == 12 and scene.dt_s == pytest.approx(0.4)
    # Pedestrians walk: pooled over the videos, 0.5 to 2 m/s.
    speeds = [s.person_speed_mps(p) for s in scenes for p in s.usable_people]
    assert 0.5 < float(np.mean(speeds)) < 2.0
    # Shared walkways: bikers are there, as moving obstacles, never people.
    assert sum(s.agent_counts().get("biker", 0) for s in scenes) > 300
    assert by_name["gates_video2"].duration_s == pytest.approx(300.0, abs=0.5)


def test_data_check_counts_the_other_agents_apart(tmp_path: Path, capsys) -> None:
    import json

    rows = sdd_walk(0, range(0, 61), (100, 200), (2, 0))  # 3 m/s
    rows += sdd_walk(1, range(0, 61), (100, 210), (0, 0), label="Biker")  # 0.5 m away
    rows += sdd_walk(2, range(0, 61), (900, 900), (0, 0))  # alone, standing
    video = _one_walker(tmp_path, rows)
    assert main(["data", "check", str(video), "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["people"] == 2 and row["other_agents"] == 1
    assert row["agents_by_kind"] == {"pedestrian": 2, "biker": 1}
    assert row["density_mean"] == 2.0 and row["density_max"] == 2  # pedestrians present
    assert row["near_fraction"] == 0.5  # pedestrian 0, near the biker
    assert row["mean_speed_mps"] == pytest.approx(1.5)  # (3 + 0) / 2, the biker left out
    assert main(["data", "check", str(video)]) == 0
    header, line = capsys.readouterr().out.splitlines()
    assert header.split()[:3] == ["scene", "people", "others"]
    assert line.split()[:3] == ["gates_video2", "2", "1"]
