"""Static result figures: paths (paper's Figure 3 style), a LiDAR scan, training curves."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from deepmotion.data.scene import Scene
from deepmotion.evaluation.baselines import make_baseline
from deepmotion.evaluation.runner import run_episodes
from deepmotion.report.figures import plot_paths, plot_scan, plot_training_curves
from deepmotion.report.palette import MARKS


def is_png(path: Path, min_side: int = 200) -> bool:
    with Image.open(path) as img:
        return img.format == "PNG" and min(img.size) >= min_side


@pytest.mark.slow
def test_paths_figure(synthetic_scene: Scene, tmp_path: Path) -> None:
    ids = synthetic_scene.people[:3]
    records = {
        "sfm": run_episodes(make_baseline("sfm"), synthetic_scene, ids),
        "straight_line": run_episodes(make_baseline("straight_line_oracle"), synthetic_scene, ids),
    }
    people = [(synthetic_scene.name, p) for p in ids]
    out = plot_paths({synthetic_scene.name: synthetic_scene}, records, people, tmp_path / "p.png")
    assert is_png(out)
    pixels = np.asarray(Image.open(out).convert("RGB")).reshape(-1, 3)
    goal = [int(MARKS["goal"][i : i + 2], 16) for i in (1, 3, 5)]
    assert (np.abs(pixels.astype(int) - goal).sum(axis=1) < 30).any()  # the yellow goal star


def test_scan_figure(synthetic_scene: Scene, tmp_path: Path) -> None:
    pid = synthetic_scene.people[0]
    assert is_png(plot_scan(synthetic_scene, pid, tmp_path / "scan.png", step=2, range_m=6.0))


def test_training_curves_read_metrics_json(tmp_path: Path) -> None:
    a = tmp_path / "a.json"
    a.write_text(
        json.dumps(
            {
                "history": [
                    {"epoch": 1, "train_loss": 3.0, "test_loss": 3.5},
                    {"epoch": 2, "train_loss": 2.0, "test_loss": 2.9},
                ]
            }
        )
    )
    b = tmp_path / "b.json"
    b.write_text(json.dumps({"train_loss": [4.0, 3.0, 2.5]}))
    out = plot_training_curves({"lstm": a, "grp": b}, tmp_path / "curves.png")
    assert out is not None and is_png(out)
    assert plot_training_curves({"x": tmp_path / "missing.json"}, tmp_path / "none.png") is None
