"""Episode bookkeeping: contact and wall events, nearest gaps (shared by simulator and replay)."""

from __future__ import annotations

import numpy as np

from deepmotion.simulator.accounting import ContactEvents, WallEvents, nearest_gap_m, smallest_gap_m


def _count(touching: np.ndarray, ids: np.ndarray) -> int:
    events = ContactEvents(1)
    for t in range(len(touching)):
        events.update(np.zeros(1, np.int64), ids[t : t + 1], touching[t : t + 1])
    return int(events.count[0])


def test_a_lasting_contact_counts_once_per_person() -> None:
    # Head-on pass: person 7 touches for 3 consecutive steps, then leaves; person 9 touches twice.
    touching = np.array([[0, 0], [1, 0], [1, 1], [1, 0], [0, 1], [0, 0]], dtype=bool)
    ids = np.array([[7, 9]] * 6)
    assert _count(touching, ids) == 3
    # The same person moving to another column does not start a new contact.
    moved = np.array([[7, -1], [-1, 7]])
    assert _count(np.array([[1, 0], [0, 1]], bool), moved) == 1
    # Padding (id -1) never touches.
    assert _count(np.array([[1, 1]], bool), np.array([[-1, -1]])) == 0


def test_episodes_not_stepped_keep_their_contacts() -> None:
    events = ContactEvents(2)
    ids = np.array([[5], [5]])
    events.update(np.array([0, 1]), ids, np.array([[True], [True]]))
    # Only episode 1 steps (episode 0 has ended): episode 0's contact is not renewed.
    events.update(np.array([1]), ids[1:], np.array([[False]]))
    events.update(np.array([0, 1]), ids, np.array([[True], [True]]))
    np.testing.assert_array_equal(events.count, [1, 2])


def test_a_stretch_of_stopped_moves_is_one_wall_event() -> None:
    walls = WallEvents(2)
    for blocked in ([1, 0], [1, 1], [1, 1], [0, 0], [1, 0]):
        walls.update(np.array([0, 1]), np.array(blocked, bool))
    np.testing.assert_array_equal(walls.count, [2, 1])


def test_nearest_gap_is_floored_and_inf_when_nobody() -> None:
    gaps = np.array([[0.5, -0.1], [np.inf, np.inf], [2.0, 1.0]])
    np.testing.assert_array_equal(nearest_gap_m(gaps), [0.0, np.inf, 1.0])
    assert np.isinf(nearest_gap_m(np.zeros((3, 0)))).all()
    assert smallest_gap_m(np.array([np.inf, 0.3, 0.7])) == 0.3
    assert smallest_gap_m(np.array([np.inf])) == float("inf")
    assert smallest_gap_m(np.zeros(0)) == float("inf")
