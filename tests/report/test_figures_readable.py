"""Figures people read without asking: units on every axis, a path hidden under another still
visible, one-epoch training curves, no dot-sized episodes in the path panels, a GIF view that
follows the robot off the map."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from deepmotion.evaluation.baselines import make_baseline
from deepmotion.evaluation.runner import run_episodes
from deepmotion.report.figures import (
    pick_figure_people,
    plot_paths,
    plot_scan,
    plot_training_curves,
)
from deepmotion.report.palette import style
from deepmotion.report.render import EpisodeCanvas, Snapshot
from deepmotion.simulator.accounting import EpisodeRecord
from deepmotion.simulator.config import SimConfig
from deepmotion.training.curve import plot_plus_curve, plot_training_curve

UNIT = re.compile(r"\(.+\)")
COUNTS = ("epoch", "round")  # axes of counts need no unit
BLUE = (31, 119, 180)  # training.curve's train-loss colour


def rgb(key: str) -> tuple[int, int, int]:
    """A method's colour (report.palette) as 0-255 RGB."""
    hex_ = style(key).colour
    return tuple(int(hex_[i : i + 2], 16) for i in (1, 3, 5))


def has_colour(
    path: Path, rgb: tuple[int, int, int], *, at_least: int = 5, top: float = 1.0
) -> bool:
    """Whether ``at_least`` pixels of the image's upper ``top`` fraction have colour ``rgb``."""
    image = np.asarray(Image.open(path).convert("RGB"))
    pixels = image[: int(len(image) * top)].reshape(-1, 3).astype(int)
    return int((np.abs(pixels - rgb).sum(axis=1) < 40).sum()) >= at_least


HISTORY = [
    {
        "epoch": 1,
        "train_loss": 3.0,
        "val_loss": 3.2,
        "test_loss": 3.4,
        "test_direction_acc_10deg": 0.4,
    }
]


@pytest.mark.slow
def test_every_axis_has_a_label_with_a_unit(saved_figures, synthetic_scene, tmp_path) -> None:
    ids = synthetic_scene.people[:2]
    records = {"sfm": run_episodes(make_baseline("sfm"), synthetic_scene, ids)}
    people = [(synthetic_scene.name, p) for p in ids]
    plot_paths({synthetic_scene.name: synthetic_scene}, records, people, tmp_path / "p.png")
    plot_scan(synthetic_scene, ids[0], tmp_path / "s.png", step=1)
    metrics = tmp_path / "m.json"
    metrics.write_text(json.dumps({"epochs": HISTORY}))
    plot_training_curves({"deepmotion_lstm": metrics}, tmp_path / "c.png")
    plot_training_curve(HISTORY, tmp_path / "one.png")
    plot_plus_curve([{"round": 0, "train_loss": 2.0, "val_goal_rate": 0.9}], tmp_path / "plus.png")
    assert len(saved_figures) == 5
    for fig in saved_figures:
        for ax in fig.axes:
            if not ax.get_visible() or not ax.axison:
                continue
            if ax.xaxis.get_visible():  # a twin's x axis is its sibling's
                label = ax.get_xlabel()
                assert UNIT.search(label) or label.startswith(COUNTS), (fig, label)
            assert UNIT.search(ax.get_ylabel()), (fig, ax.get_ylabel())


def test_a_path_on_top_of_another_leaves_it_visible(synthetic_scene, tmp_path) -> None:
    ids = synthetic_scene.people[:1]
    same = run_episodes(make_baseline("straight_line_oracle"), synthetic_scene, ids)
    records = {"sfm": same, "dwa": same}  # identical paths, each in its own colour
    out = plot_paths(
        {synthetic_scene.name: synthetic_scene},
        records,
        [(synthetic_scene.name, ids[0])],
        tmp_path / "p.png",
    )
    # In the panel (the legend, below it, shows both colours anyway).
    assert has_colour(out, rgb("sfm"), at_least=50, top=0.85)
    assert has_colour(out, rgb("dwa"), at_least=50, top=0.85)


@pytest.mark.slow
def test_one_epoch_curves_show_their_points(saved_figures, tmp_path) -> None:
    out = plot_training_curve(HISTORY, tmp_path / "one.png")
    ax = saved_figures[0].axes[0]
    lo, hi = ax.get_xlim()
    assert [t for t in ax.get_xticks() if lo <= t <= hi] == [1.0]  # whole epochs only
    assert has_colour(out, BLUE)  # the train-loss marker; a bare line of one point draws nothing
    metrics = tmp_path / "m.json"
    metrics.write_text(json.dumps({"epochs": HISTORY}))
    curves = plot_training_curves({"deepmotion_lstm": metrics}, tmp_path / "c.png")
    assert curves is not None and has_colour(curves, rgb("deepmotion_lstm"))


def _record(pid: int, steps: int) -> EpisodeRecord:
    human = np.cumsum(np.ones((steps + 1, 2)) * 0.5, axis=0)
    return EpisodeRecord("s", pid, human, human, 0, 0, 1.0, "goal", steps, close_contacts=0)


def test_episodes_shorter_than_3_s_are_left_out_of_the_path_panels() -> None:
    records = [_record(1, 5), _record(2, 7), _record(3, 8), _record(4, 30), _record(5, 2)]
    # 0.4 s steps: 8 steps = 3.2 s is kept, 7 steps = 2.8 s is not.
    assert pick_figure_people(records, 6, seed=0) == [("s", 3), ("s", 4)]
    assert pick_figure_people(records, 1, seed=0)[0] in {("s", 3), ("s", 4)}
    # Nobody that long: the longest ones rather than no figure.
    assert pick_figure_people(records[:2], 1, seed=0) == [("s", 2)]


def test_the_gif_view_follows_the_robot_off_the_map(synthetic_scene) -> None:
    track = synthetic_scene.track(synthetic_scene.people[0])
    canvas = EpisodeCanvas(
        synthetic_scene, goal_xy_m=track.goal_xy_m, human_xy_m=track.xy_m, config=SimConfig()
    )
    lo, hi = canvas.home_m
    far = hi + np.array([25.0, 10.0])
    snap = Snapshot(
        step=3,
        robot_xy_m=far,
        scan_m=np.full(360, 30.0),
        people_xy_m=np.zeros((0, 2)),
        path_xy_m=np.array([track.xy_m[0], far]),
    )
    frame = canvas.draw(snap)
    x0, x1 = canvas.ax.get_xlim()
    y0, y1 = canvas.ax.get_ylim()
    assert x0 < far[0] < x1 and y0 < far[1] < y1  # the robot is in view
    assert np.isclose(x1 - x0, hi[0] - lo[0]) and "follows" in canvas.text.get_text()
    # Back on the map, the view is the map again.
    home = Snapshot(3, track.xy_m[1], np.full(360, 30.0), np.zeros((0, 2)), track.xy_m[:2])
    canvas.draw(home)
    assert np.allclose(canvas.ax.get_xlim(), (lo[0], hi[0]))
    assert frame.shape[2] == 3
