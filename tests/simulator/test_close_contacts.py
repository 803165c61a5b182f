"""Contacts at two thresholds: body contact (centres within both radii, 0.4 m) and close contact
(centres within SimConfig.close_contact_m, 0.2 m), one accounting for closed loop and replay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deepmotion.data.scene import Scene, load_scene
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.baselines import make_baseline
from deepmotion.evaluation.runner import run_episodes
from deepmotion.simulator.accounting import people_nearby
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.recorded import recorded_episodes
from tests.helpers import metric_homography, write_scene


def standing_people_scene(tmp_path: Path, lateral_m: dict[int, tuple[float, float]]) -> Scene:
    """Person 1 walks +x along y = 5 at 0.25 m/s (0.1 m per frame); every other person ``pid``
    stands at ``lateral_m[pid] = (x, y offset)`` for the whole recording. Empty map."""
    rows_px, cols_px, pixel_m = 200, 240, 0.05
    rows = []
    for t in range(81):
        frame = 10 * t
        rows.append((frame, 1, 1.0 + 0.1 * t, 5.0))
        for pid, (x, dy) in lateral_m.items():
            rows.append((frame, pid, x, 5.0 + dy))
    folder = write_scene(
        tmp_path / "standing",
        np.zeros((rows_px, cols_px), bool),
        metric_homography(pixel_m, rows_px),
        rows,
    )
    return load_scene(folder)


def test_people_nearby_thresholds_on_centre_distance(tmp_path: Path) -> None:
    scene = standing_people_scene(tmp_path, {2: (5.0, 0.15), 3: (5.0, 0.35), 4: (5.0, 0.45)})
    near = people_nearby(scene, np.array([0]), np.array([[5.0, 5.0]]), np.array([1]), SimConfig())
    by_id = {int(i): c for i, c in zip(near.ids[0], range(near.ids.shape[1]), strict=True)}
    assert near.centre_m[0, by_id[2]] == pytest.approx(0.15)
    assert [bool(near.touching[0, by_id[p]]) for p in (2, 3, 4)] == [True, True, False]
    assert [bool(near.close[0, by_id[p]]) for p in (2, 3, 4)] == [True, False, False]
    # Absent people (ids -1, and the excluded person 1) never touch at either threshold.
    absent = near.ids[0] < 0
    assert not (near.touching[0, absent].any() or near.close[0, absent].any())
    assert np.isinf(near.centre_m[0, absent]).all()


@pytest.mark.slow
def test_two_thresholds_count_events_once_per_person(tmp_path: Path) -> None:
    # Person 2 stands 0.05 m beside the line: body contact for 7 steps, close contact for 3.
    # Person 3 stands 0.3 m beside it: a body contact, never a close one.
    scene = standing_people_scene(tmp_path, {2: (4.0, 0.05), 3: (6.0, 0.3)})
    (replayed,) = recorded_episodes(scene, [1])
    assert np.sum(np.asarray(replayed.gaps_m) <= 0) >= 7  # the contacts last several steps...
    assert replayed.contacts == 2  # ...and count once per person
    assert replayed.close_contacts == 1
    # The closed loop counts them with the same accounting (a robot on the recorded line).
    (walked,) = run_episodes(make_baseline("straight_line_oracle"), scene, [1])
    assert (walked.contacts, walked.close_contacts) == (2, 1)
    # The threshold is the simulator's: at 0.35 m person 3 is a close contact too.
    wide = SimConfig(close_contact_m=0.35)
    (replayed_wide,) = recorded_episodes(scene, [1], wide)
    (walked_wide,) = run_episodes(make_baseline("straight_line_oracle"), scene, [1], wide)
    assert replayed_wide.close_contacts == walked_wide.close_contacts == 2
    assert replayed_wide.contacts == 2  # the body contact does not depend on it


def test_a_close_contact_left_and_entered_again_is_two_events(tmp_path: Path) -> None:
    """Person 1 passes person 2 at 0.1 m, person 2 steps aside to 0.3 m for one frame and
    back: one body contact (never broken), two close contacts."""
    rows_px, cols_px, pixel_m = 200, 240, 0.05
    rows = []
    for t in range(41):
        rows.append((10 * t, 1, 5.0, 5.0))  # person 1 stands
        dy = 0.3 if t == 20 else 0.1
        rows.append((10 * t, 2, 5.0, 5.0 + dy))
    rows.append((410, 1, 8.0, 5.0))  # person 1 leaves at the end (a goal to walk to)
    folder = write_scene(
        tmp_path / "aside",
        np.zeros((rows_px, cols_px), bool),
        metric_homography(pixel_m, rows_px),
        rows,
    )
    scene = load_scene(folder)
    (r,) = recorded_episodes(scene, [1])
    assert (r.contacts, r.close_contacts) == (1, 2)


def test_close_contact_threshold_is_checked() -> None:
    with pytest.raises(DeepMotionError, match="close_contact_m"):
        SimConfig(close_contact_m=float("nan"))
    with pytest.raises(DeepMotionError, match="close_contact_m"):
        SimConfig(close_contact_m=-0.1)
