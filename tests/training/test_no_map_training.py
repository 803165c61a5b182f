"""Every network trains on a scene without a map (a four-column file) and its checkpoint runs
there in closed loop."""

from __future__ import annotations

from pathlib import Path

import pytest

from deepmotion.cli.main import main
from deepmotion.data.scene import Scene, load_scene
from deepmotion.evaluation.results import load_results
from deepmotion.training.train import TrainConfig, train_run
from tests.helpers import write_four_column
from tests.models.tiny import TINY


@pytest.fixture(scope="module")
def four_column_file(synthetic_scene: Scene, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The synthetic scene's people as a four-column file (the corridor's walls are gone)."""
    rows = [
        (int(f), pid, float(x), float(y))
        for pid, track in synthetic_scene.tracks.items()
        for f, (x, y) in zip(track.frames, track.xy_m, strict=True)
    ]
    return write_four_column(tmp_path_factory.mktemp("four") / "corridor.txt", sorted(rows))


@pytest.mark.parametrize("method", ["deepmotion_lstm", "deepmotion_conv", "grp", "emp"])
def test_a_paper_network_trains_without_a_map(
    four_column_file: Path, tmp_path: Path, method: str
) -> None:
    scene = load_scene(four_column_file)
    assert not scene.has_map
    config = TrainConfig(method=method, epochs=1, max_people=8, batch_tracks=4, seed=1)
    best = train_run(config, [scene], tmp_path / method, model_config=TINY[method], progress=False)
    assert best.is_file() and (tmp_path / method / "metrics.json").is_file()


def test_deepmotion_plus_trains_and_runs_without_a_map(
    four_column_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from deepmotion.pipeline.plus import plus_train_config, train_plus_run

    scene = load_scene(four_column_file)
    config = plus_train_config(round_epochs=(1, 1), max_people=6, rollout_steps_per_episode=5)
    best = train_plus_run(config, [scene], tmp_path / "plus", progress=False)
    assert best.is_file()
    out = tmp_path / "eval"
    argv = ["evaluate", "--checkpoint", str(best), "--data", str(four_column_file)]
    assert main([*argv, "--out", str(out), "--max-steps", "10", "--no-figures"]) == 0
    results = load_results(out / "results.json")
    assert results["methods"]["deepmotion_plus"]["wall_collisions"] == 0.0
    capsys.readouterr()
