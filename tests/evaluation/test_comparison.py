"""Paired differences to straight_line and the interaction subset, on constructed data."""

from __future__ import annotations

import numpy as np
import pytest

from deepmotion.data.scene import Scene, load_scene
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.comparison import (
    compare_rows,
    interaction_episodes,
    interaction_people,
    paired_difference,
)
from deepmotion.evaluation.metrics import dtw, spd, summarize
from deepmotion.evaluation.results import build_results, format_markdown
from deepmotion.simulator.accounting import EpisodeRecord
from tests.helpers import metric_homography, write_scene


def record(pid: int, human: np.ndarray, offset_m: float, scene: str = "s") -> EpisodeRecord:
    """An episode whose path is the person's shifted sideways by ``offset_m`` (start kept)."""
    path = human + np.array([0.0, offset_m])
    path[0] = human[0]
    return EpisodeRecord(
        scene, pid, path, human.copy(), 0, 0, np.inf, "goal", len(path) - 1, close_contacts=0
    )


def humans(n: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [np.cumsum(rng.normal(0.5, 0.2, (rng.integers(5, 15), 2)), axis=0) for _ in range(n)]


def test_a_row_better_on_every_episode_has_an_interval_below_zero() -> None:
    tracks = humans(30)
    rng = np.random.default_rng(1)
    reference = [record(i, h, 1.0 + rng.uniform(0, 2)) for i, h in enumerate(tracks)]
    better = [record(i, h, rng.uniform(0.1, 0.9)) for i, h in enumerate(tracks)]
    out = paired_difference(better, reference, seed=3, n_resamples=500)
    assert out["n"] == 30
    for metric, fn in (("dtw", dtw), ("spd", spd)):
        diffs = [
            fn(b.path_xy_m, b.human_xy_m) - fn(r.path_xy_m, r.human_xy_m)
            for b, r in zip(better, reference, strict=True)
        ]
        assert max(diffs) < 0  # better on every episode...
        assert out[metric] == pytest.approx(np.mean(diffs))
        low, high = out["ci95"][metric]
        assert low <= out[metric] <= high < 0  # ...so the interval excludes 0
    # The other way round: above 0. Seeded: the same seed gives the same interval.
    worse = paired_difference(reference, better, seed=3, n_resamples=500)
    assert worse["ci95"]["dtw"][0] > 0
    assert paired_difference(better, reference, seed=3, n_resamples=500) == out


def test_identical_rows_differ_by_exactly_zero_in_any_episode_order() -> None:
    tracks = humans(12)
    rows = [record(i, h, 0.7) for i, h in enumerate(tracks)]
    out = paired_difference(rows, list(reversed(rows)), n_resamples=200)
    for metric in ("dtw", "spd"):
        assert out[metric] == 0.0
        assert out["ci95"][metric] == [0.0, 0.0]


def test_paired_difference_needs_the_same_episodes() -> None:
    tracks = humans(4)
    rows = [record(i, h, 0.5) for i, h in enumerate(tracks)]
    with pytest.raises(DeepMotionError, match="same people"):
        paired_difference(rows, rows[:3])
    with pytest.raises(DeepMotionError, match="twice"):
        paired_difference([*rows, rows[0]], rows)
    # Same person id in another scene is another episode.
    other = [record(0, tracks[0], 0.5, scene="t")]
    with pytest.raises(DeepMotionError, match="same people"):
        paired_difference(other, rows)


@pytest.fixture(scope="module")
def crossing_scene(tmp_path_factory: pytest.TempPathFactory) -> Scene:
    """Along y = 5 person 1 walks +x and person 2 walks -x on y = 5.9: they pass 0.9 m apart.
    Person 3 walks on y = 8, never within 1 m of anybody. Person 4 walks along person 1's
    line, but only after person 1 has left (the same places, never at the same time)."""
    rows = []
    for t in range(21):
        rows.append((10 * t, 1, 1.0 + 0.5 * t, 5.0))
        rows.append((10 * t, 2, 11.0 - 0.5 * t, 5.9))
        rows.append((10 * t, 3, 1.0 + 0.5 * t, 8.0))
        rows.append((10 * (t + 30), 4, 1.0 + 0.5 * t, 5.0))
    folder = write_scene(
        tmp_path_factory.mktemp("cmp") / "crossing",
        np.zeros((200, 240), bool),
        metric_homography(0.05, 200),
        rows,
    )
    return load_scene(folder)


def test_interaction_subset_is_who_came_within_one_metre(crossing_scene: Scene) -> None:
    assert interaction_people(crossing_scene, [1, 2, 3, 4]) == [1, 2]
    assert interaction_people(crossing_scene, [3, 1]) == [1]
    # The threshold is a centre distance: at 0.85 m the 0.9 m pass no longer counts, and at
    # 3.1 m person 3 (3 m from person 1's line, 2.1 m from person 2's) counts.
    assert interaction_people(crossing_scene, [1, 2, 3, 4], within_m=0.85) == []
    assert interaction_people(crossing_scene, [1, 2, 3, 4], within_m=3.1) == [1, 2, 3]
    records = [record(p, crossing_scene.track(p).xy_m, 0.2, "crossing") for p in (1, 3, 4)]
    assert interaction_episodes([crossing_scene], records) == {("crossing", 1)}


def test_compare_rows_adds_paired_and_subset_entries(crossing_scene: Scene) -> None:
    tracks = {p: crossing_scene.track(p).xy_m for p in (1, 2, 3, 4)}
    floor = [record(p, h, 1.0, "crossing") for p, h in tracks.items()]
    close = [record(p, h, 0.3, "crossing") for p, h in tracks.items()]
    interaction = interaction_episodes([crossing_scene], floor)
    extras = compare_rows(
        {"straight_line": floor, "close": close}, interaction, seed=0, n_resamples=200
    )
    assert extras["straight_line"]["vs_straight_line"]["dtw"] == 0.0
    assert extras["close"]["vs_straight_line"]["ci95"]["dtw"][1] < 0
    sub = extras["close"]["interaction"]
    assert sub["n"] == 2 and sub["within_m"] == 1.0
    expected = np.mean([dtw(r.path_xy_m, r.human_xy_m) for r in close if r.person_id in (1, 2)])
    assert sub["dtw"] == pytest.approx(expected)
    assert sub["vs_straight_line"]["n"] == 2
    # No one in the subset: n 0 and nothing else to report.
    empty = compare_rows({"close": close}, set(), n_resamples=50)
    assert empty["close"]["interaction"] == {"within_m": 1.0, "n": 0}
    assert "vs_straight_line" not in empty["close"]
    # The markdown shows both.
    rows = {"straight_line": floor, "close": close}
    summaries = {key: {**summarize(rows[key], n_resamples=50), **extras[key]} for key in extras}
    text = format_markdown(build_results(summaries, config={}, split={}), title="T")
    assert "DTW - straight_line (m)" in text and "## Interaction subset" in text
    assert "| `close` | 2 |" in text
