"""The training loop: learns a trivial case, same seed same result, resume == uninterrupted."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from deepmotion.cli.main import main
from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.models.checkpoint import load_checkpoint, read_payload
from deepmotion.models.registry import build_model
from deepmotion.simulator.encoding import encode_target
from deepmotion.simulator.samples import Samples
from deepmotion.training.metrics import evaluate_samples
from deepmotion.training.train import TrainConfig, train_epoch, train_run
from tests.models.tiny import TINY


def _empty_scene_samples(n_tracks: int, steps: int, seed: int) -> Samples:
    """An empty scene (every beam at 30 m); each track walks straight at its goal at 1.3 m/s."""
    rng = np.random.default_rng(seed)
    n = n_tracks * steps
    angle = np.repeat(rng.uniform(0, 2 * np.pi, n_tracks), steps)
    distance = rng.uniform(1.0, 15.0, n)
    goal = np.stack([np.cos(angle), np.sin(angle)], axis=1) * distance[:, None]
    target = encode_target(np.zeros((n, 2)), goal)
    scans = np.full((n, 360), 30.0, np.float32)
    return Samples(
        scan_prev_m=scans,
        scan_m=scans,
        target=target,
        direction_bin=np.argmax(target[:, :360], axis=1).astype(np.int64),
        speed_mps=np.full(n, 1.3, np.float32),
        offsets=np.arange(0, n + 1, steps, dtype=np.int64),
        scene=np.array(["empty"] * n_tracks),
        person_id=np.arange(n_tracks),
    )


@pytest.mark.parametrize("method", ["deepmotion_conv"])
@pytest.mark.slow
def test_tiny_network_learns_to_walk_at_the_goal(method: str) -> None:
    torch.manual_seed(0)
    model = build_model(method, TINY[method])
    model.set_speed_bias(1.0)  # as the trainer does: start near walking speed
    config = TrainConfig(method=method, batch_steps=32, batch_tracks=4, rotate=True)
    optimizer = torch.optim.Adadelta(model.parameters(), lr=1.0, rho=0.95, weight_decay=0.001)
    train = _empty_scene_samples(64, 8, seed=0)
    test = _empty_scene_samples(32, 8, seed=1)
    rng = np.random.default_rng(0)
    before = evaluate_samples(model, test, sigma_bins=5.0)["direction_acc_10deg"]
    for _ in range(25):
        train_epoch(model, optimizer, train, config, rng)
    after = evaluate_samples(model, test, sigma_bins=5.0)
    assert before < 0.3
    assert after["direction_acc_10deg"] > 0.9, after
    assert after["speed_mae_mps"] < 0.3, after


def _tiny_run(scene: Scene, out: Path, **kw) -> tuple[TrainConfig, dict]:
    config = TrainConfig(method="deepmotion_lstm", epochs=2, patience=5, batch_tracks=8, seed=7)
    train_run(config, [scene], out, model_config=TINY["deepmotion_lstm"], progress=False, **kw)
    return config, json.loads((out / "metrics.json").read_text())


def _weights(path: Path) -> dict[str, torch.Tensor]:
    if path.name == "last.pt":  # the training state holds a checkpoint of the model
        return read_payload(path)["model"]["state_dict"]
    return load_checkpoint(path)[0].state_dict()


@pytest.mark.slow
def test_run_writes_its_files_and_same_seed_same_metrics(
    synthetic_scene: Scene, tmp_path: Path
) -> None:
    _, a = _tiny_run(synthetic_scene, tmp_path / "a")
    _, b = _tiny_run(synthetic_scene, tmp_path / "b")
    for name in ("best.pt", "last.pt", "split.json", "metrics.json", "training_curve.png"):
        assert (tmp_path / "a" / name).is_file(), name
    assert len(a["epochs"]) == 2
    strip = lambda m: [{k: v for k, v in r.items() if k != "time_s"} for r in m["epochs"]]  # noqa: E731
    assert strip(a) == strip(b)
    for k, v in _weights(tmp_path / "a" / "best.pt").items():
        assert torch.equal(v, _weights(tmp_path / "b" / "best.pt")[k]), k
    row = a["epochs"][0]
    assert 0 <= row["test_direction_acc_10deg"] <= 1 and row["test_speed_mae_mps"] >= 0
    split = json.loads((tmp_path / "a" / "split.json").read_text())
    assert split["seed"] == 7 and split["train"] and split["test"]
    # a different seed gives different figures
    other = TrainConfig(method="deepmotion_lstm", epochs=1, batch_tracks=8, seed=8)
    train_run(
        other,
        [synthetic_scene],
        tmp_path / "c",
        model_config=TINY["deepmotion_lstm"],
        progress=False,
    )
    c = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert c["epochs"][0]["train_loss"] != a["epochs"][0]["train_loss"]


@pytest.mark.slow
def test_interrupted_then_resumed_equals_uninterrupted(
    synthetic_scene: Scene, tmp_path: Path
) -> None:
    _, full = _tiny_run(synthetic_scene, tmp_path / "full")

    class Interrupted(Exception):
        pass

    def stop_after_first(epoch: int, row: dict) -> None:
        if epoch == 1:
            raise Interrupted

    with pytest.raises(Interrupted):
        _tiny_run(synthetic_scene, tmp_path / "cut", on_epoch_end=stop_after_first)
    with pytest.raises(DeepMotionError, match="--resume"):
        _tiny_run(synthetic_scene, tmp_path / "cut")
    _, resumed = _tiny_run(synthetic_scene, tmp_path / "cut", resume=True)
    assert [r["train_loss"] for r in resumed["epochs"]] == [r["train_loss"] for r in full["epochs"]]
    for name in ("last.pt", "best.pt"):
        a, b = _weights(tmp_path / "full" / name), _weights(tmp_path / "cut" / name)
        for k in a:
            assert torch.equal(a[k], b[k]), (name, k)
    # a finished run resumed with more epochs goes on from where it stopped
    longer = TrainConfig(method="deepmotion_lstm", epochs=3, patience=5, batch_tracks=8, seed=7)
    train_run(
        longer,
        [synthetic_scene],
        tmp_path / "cut",
        model_config=TINY["deepmotion_lstm"],
        progress=False,
        resume=True,
    )
    extended = json.loads((tmp_path / "cut" / "metrics.json").read_text())
    assert len(extended["epochs"]) == 3 and extended["epochs"][:2] == resumed["epochs"]
    with pytest.raises(DeepMotionError, match="different configuration"):
        config = TrainConfig(method="deepmotion_lstm", epochs=2, patience=5, batch_tracks=8, seed=9)
        train_run(config, [synthetic_scene], tmp_path / "cut", resume=True, progress=False)


@pytest.mark.slow
def test_train_command(synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "run"
    code = main(
        [
            "train",
            "--method",
            "emp",
            "--data",
            str(synthetic_dir),
            "--out",
            str(out),
            "--epochs",
            "1",
            "--max-people",
            "10",
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "epoch   1/1" in printed and str(out / "best.pt") in printed
    assert f"deepmotion evaluate --checkpoint {out / 'best.pt'}" in printed  # what to run next
    assert f"deepmotion export --checkpoint {out / 'best.pt'}" in printed
    _model, meta = load_checkpoint(out / "best.pt")
    assert meta.method == "emp" and meta.run_config["max_people"] == 10
    assert main(["train", "--method", "emp", "--data", str(synthetic_dir), "--out", str(out)]) == 1
    assert "--resume" in capsys.readouterr().err
