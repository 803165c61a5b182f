from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from deepmotion import DeepMotionWarning, load_scene, simulate_scan
from deepmotion.simulator.lidar import scene_walls
from deepmotion.simulator.raycast import cast_beams, cast_rays
from tests.helpers import metric_homography, rotation_about_origin, write_scene

PIXEL_M = 0.05


def _room(tmp_path: Path, people: list[tuple[int, int, float, float]] | None = None):
    """A 10 m x 10 m room (200 x 200 px) with 0.5 m thick walls; free inside [0.5, 9.5) m."""
    occ = np.zeros((200, 200), bool)
    occ[:10, :] = occ[-10:, :] = occ[:, :10] = occ[:, -10:] = True
    rows = people or [(0, 1, 5.0, 5.0), (10, 1, 5.1, 5.0)]
    return load_scene(write_scene(tmp_path / "room", occ, metric_homography(PIXEL_M, 200), rows))


def _empty(tmp_path: Path, rows: list[tuple[int, int, float, float]], name: str = "empty"):
    occ = np.zeros((400, 400), bool)
    with warnings.catch_warnings():  # people standing as LiDAR targets: nobody moves, as meant
        warnings.simplefilter("ignore", DeepMotionWarning)
        return load_scene(write_scene(tmp_path / name, occ, metric_homography(PIXEL_M, 400), rows))


def test_square_room_matches_closed_form_within_one_pixel(tmp_path: Path) -> None:
    scene = _room(tmp_path)
    xy = np.array([5.0, 5.0])
    scan = simulate_scan(scene, 0, xy, exclude=1)
    # Wall pixels end at 0.475 m and 9.475 m on both axes: the free box is (0.475, 9.475)^2.
    angles = np.radians(np.arange(360))
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (9.475 - 5.0) / c, (0.475 - 5.0) / c)
        ty = np.where(s > 0, (9.475 - 5.0) / s, (0.475 - 5.0) / s)
    expected = np.minimum(np.abs(tx), np.abs(ty))
    assert scan.shape == (360,)
    assert np.max(np.abs(scan - expected)) <= PIXEL_M * np.sqrt(2)
    assert scan[0] == pytest.approx(4.475, abs=PIXEL_M)
    assert scan[45] == pytest.approx(4.475 * np.sqrt(2), abs=PIXEL_M * 1.5)


def test_off_centre_robot_in_room(tmp_path: Path) -> None:
    scene = _room(tmp_path)
    scan = simulate_scan(scene, 0, np.array([2.0, 7.0]), exclude=1)
    assert scan[0] == pytest.approx(9.475 - 2.0, abs=PIXEL_M)  # +x
    assert scan[90] == pytest.approx(9.475 - 7.0, abs=PIXEL_M)  # +y
    assert scan[180] == pytest.approx(2.0 - 0.475, abs=PIXEL_M)  # -x
    assert scan[270] == pytest.approx(7.0 - 0.475, abs=PIXEL_M)  # -y


@pytest.mark.parametrize("bearing_deg", [0, 30, 90, 200, 359])
def test_one_disc_at_known_bearing_and_distance(tmp_path: Path, bearing_deg: int) -> None:
    robot = np.array([10.0, 10.0])
    d = 4.0
    person = robot + d * np.array(
        [np.cos(np.radians(bearing_deg)), np.sin(np.radians(bearing_deg))]
    )
    scene = _empty(tmp_path, [(0, 1, *robot), (6, 1, *robot), (0, 2, *person), (6, 2, *person)])
    scan = simulate_scan(scene, 0, robot, exclude=1, person_radius_m=0.2)
    assert scan[bearing_deg] == pytest.approx(d - 0.2, abs=1e-5)
    # The disc spans asin(0.2 / 4) = 2.87 degrees each side: beams 1 and 2 off hit it exactly.
    for off in (1, 2):
        delta = np.radians(off)
        expected = d * np.cos(delta) - np.sqrt(0.2**2 - (d * np.sin(delta)) ** 2)
        assert scan[(bearing_deg + off) % 360] == pytest.approx(expected, abs=1e-5)
        assert scan[(bearing_deg - off) % 360] == pytest.approx(expected, abs=1e-5)
    far = np.ones(360, bool)
    far[[(bearing_deg + k) % 360 for k in range(-2, 3)]] = False
    assert np.all(scan[far] == 30.0)


def test_beam_index_convention_counter_clockwise_from_x(tmp_path: Path) -> None:
    robot = np.array([10.0, 10.0])
    rows = [(0, 1, *robot), (6, 1, *robot), (0, 2, 10.0, 13.0), (6, 2, 10.0, 13.0)]
    scan = simulate_scan(_empty(tmp_path, rows), 0, robot, exclude=1)
    assert int(np.argmin(scan)) == 90  # a person due +y is at beam 90


def test_excluded_person_is_invisible_and_others_follow_frames(tmp_path: Path) -> None:
    robot = np.array([10.0, 10.0])
    rows = [(0, 1, 12.0, 10.0), (6, 1, 12.0, 10.0), (6, 2, 10.0, 12.0), (12, 2, 10.0, 12.5)]
    scene = _empty(tmp_path, rows)
    assert simulate_scan(scene, 0, robot, exclude=1).min() == 30.0
    assert simulate_scan(scene, 0, robot)[0] == pytest.approx(1.8)
    # person 2 appears at frame 6 only; no interpolation, nobody after the recording
    assert simulate_scan(scene, 6, robot, exclude=1)[90] == pytest.approx(1.8)
    assert simulate_scan(scene, 3, robot, exclude=1).min() == 30.0
    assert simulate_scan(scene, 18, robot, exclude=1).min() == 30.0


def test_range_cap_and_raw_metres(tmp_path: Path) -> None:
    scene = _room(tmp_path)
    scan30 = simulate_scan(scene, 0, np.array([5.0, 5.0]), exclude=1, range_m=30.0)
    scan3 = simulate_scan(scene, 0, np.array([5.0, 5.0]), exclude=1, range_m=3.0)
    assert scan30.max() > 6.0
    np.testing.assert_array_equal(scan3, 3.0)  # every wall is farther than 3 m: all at the cap
    scan6 = simulate_scan(scene, 0, np.array([2.0, 5.0]), exclude=1, range_m=6.0)
    assert scan6[180] == pytest.approx(1.525, abs=PIXEL_M)
    assert scan6[0] == 6.0


def test_batch_matches_single_scans(synthetic_scene) -> None:
    track = synthetic_scene.track(synthetic_scene.people[0])
    frames = track.frames[:5]
    xy = track.xy_m[:5]
    batch = simulate_scan(synthetic_scene, frames, xy, exclude=track.person_id)
    assert batch.shape == (5, 360)
    for i in range(5):
        np.testing.assert_array_equal(
            batch[i], simulate_scan(synthetic_scene, frames[i], xy[i], track.person_id)
        )


def _rotated_copy(scene, folder: Path, deg: float):
    """The same scene with every position and the map rotated by ``deg`` about the origin."""
    from PIL import Image

    rot = rotation_about_origin(deg)
    rows = []
    for pid, t in scene.tracks.items():
        xy = t.xy_m @ rot[:2, :2].T
        rows += [(int(f), pid, float(p[0]), float(p[1])) for f, p in zip(t.frames, xy, strict=True)]
    folder.mkdir()
    Image.fromarray(scene.obstacle_map.occupied.astype(np.uint8) * 255).save(folder / "map.png")
    (folder / "H.txt").write_text(
        "\n".join(" ".join(repr(float(v)) for v in r) for r in rot @ scene.obstacle_map.homography)
    )
    (folder / "obsmat.txt").write_text(
        "".join(f"{f} {p} {x!r} 0 {y!r} 0 0 0\n" for f, p, x, y in rows)
    )
    return load_scene(folder)


@pytest.mark.parametrize("k", [1, 17, 90, 233])
@pytest.mark.slow
def test_rotating_the_scene_rolls_the_scan(synthetic_scene, tmp_path: Path, k: int) -> None:
    rotated = _rotated_copy(synthetic_scene, tmp_path / f"rot{k}", float(k))
    rot = rotation_about_origin(k)[:2, :2]
    pids = synthetic_scene.people[:8]
    frames = np.array([synthetic_scene.track(p).frames[3] for p in pids])
    xy = np.array([synthetic_scene.track(p).xy_m[3] for p in pids])
    base = simulate_scan(synthetic_scene, frames, xy, exclude=np.array(pids))
    turned = simulate_scan(rotated, frames, xy @ rot.T, exclude=np.array(pids))
    close = np.isclose(turned, np.roll(base, k, axis=1), atol=1e-4)
    # Exact up to float rounding; a beam that grazes a disc edge may flip (at most a handful).
    assert close.mean() > 0.998
    np.testing.assert_allclose(np.median(np.abs(turned - np.roll(base, k, axis=1))), 0.0, atol=1e-6)


def test_robot_inside_a_disc_sees_zero(tmp_path: Path) -> None:
    rows = [(0, 1, 10.0, 10.0), (6, 1, 10.0, 10.0), (0, 2, 10.1, 10.0), (6, 2, 10.1, 10.0)]
    scan = simulate_scan(_empty(tmp_path, rows), 0, np.array([10.0, 10.0]), exclude=1)
    np.testing.assert_array_equal(scan, 0.0)


def test_cast_rays_matches_beams_on_beam_directions(synthetic_scene) -> None:
    walls = scene_walls(synthetic_scene)
    origin = np.array([[3.0, 2.0], [8.0, 4.5]])
    beams = cast_beams(origin, walls.centres_m, walls.radii_m, None, 360, 30.0)
    for b in (0, 45, 90, 137, 270):
        d = np.array([[np.cos(np.radians(b)), np.sin(np.radians(b))]] * 2)
        # 0.1 mm: a beam grazing a wall disc moves its hit by tens of micrometres for a last-bit
        # change of its direction (seen between numpy builds: 61 um at 45 degrees).
        np.testing.assert_allclose(cast_rays(origin, d, walls, 30.0), beams[:, b], atol=1e-4)


@pytest.mark.realdata
def test_eth_scans_are_sane(seq_eth) -> None:
    track = seq_eth.track(seq_eth.people[10])
    scan = simulate_scan(seq_eth, track.frames[0], track.xy_m[0], exclude=track.person_id)
    assert scan.shape == (360,)
    assert 0.0 < scan.min() < scan.max() <= 30.0
