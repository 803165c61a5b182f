"""A table's trainings start longest first (so the cores finish together) and come back in
the table's order, each the same as when trained alone."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from deepmotion.data.scene import load_scene
from deepmotion.data.split import split_people
from deepmotion.data.synthetic import SyntheticSceneConfig, write_synthetic_scene
from deepmotion.pipeline.executor import LocalExecutor
from deepmotion.pipeline.reproduce import (
    TRAIN_COST,
    ReproduceConfig,
    train_networks,
    training_jobs,
)
from tests.helpers import without_timings


class Recording(LocalExecutor):
    """Runs in this process and records the order in which tasks were handed over."""

    def __init__(self) -> None:
        super().__init__(1)
        self.order: list[str] = []

    def run(self, tasks, on_done=None, poll=None) -> list[Any]:  # type: ignore[override]
        self.order += [t.name for t in tasks]
        return super().run(tasks, on_done, poll)


@pytest.mark.slow
def test_the_costliest_training_starts_first_and_results_keep_the_table_order(
    tmp_path: Path,
) -> None:
    scene = load_scene(
        write_synthetic_scene(
            tmp_path / "s", seed=3, config=SyntheticSceneConfig(n_people=10, duration_s=30.0)
        )
    )
    split = split_people([scene], seed=0)
    config = ReproduceConfig(
        epochs=1, max_people=6, networks=("deepmotion_lstm", "deepmotion_conv")
    )
    assert TRAIN_COST["deepmotion_conv"] > TRAIN_COST["deepmotion_lstm"]
    jobs = training_jobs([scene], split, tmp_path / "t", config)
    assert [j.method for j in jobs] == ["deepmotion_lstm", "deepmotion_conv"]
    frames = sum(len(scene.track(p)) for _, p in split.train)
    assert jobs[1].cost == pytest.approx(TRAIN_COST["deepmotion_conv"] * frames)
    executor = Recording()
    trained = train_networks(
        [scene], split, tmp_path / "t", config, lambda *a: None, executor=executor
    )
    assert executor.order == ["train deepmotion_conv", "train deepmotion_lstm"]
    assert list(trained) == ["deepmotion_lstm", "deepmotion_conv"]
    # The LSTM trained second is the LSTM trained alone.
    alone = train_networks(
        [scene],
        split,
        tmp_path / "alone",
        ReproduceConfig(epochs=1, max_people=6, networks=("deepmotion_lstm",)),
        lambda *a: None,
    )
    a = json.loads((trained["deepmotion_lstm"].run_dir / "metrics.json").read_text())
    b = json.loads((alone["deepmotion_lstm"].run_dir / "metrics.json").read_text())
    assert without_timings(a) == without_timings(b)
