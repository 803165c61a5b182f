"""``train --resume`` with a damaged or foreign last.pt: one error naming last.pt, before any
training, and the file left as it was."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
import torch

from deepmotion.cli.main import main
from deepmotion.data.scene import Scene
from deepmotion.models.registry import build_model
from deepmotion.training.train import TrainConfig, train_run
from tests.models.tiny import TINY

FLAGS = ["--epochs", "2", "--patience", "5", "--batch", "8", "--seed", "7", "--max-people", "10"]


def _run(scene: Scene, out: Path, method: str) -> Path:
    config = TrainConfig(method=method, epochs=1, patience=5, batch_tracks=8, seed=7, max_people=10)
    train_run(config, [scene], out, model_config=TINY[method], progress=False)
    return out


@pytest.fixture(scope="module")
def runs(synthetic_scene: Scene, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("runs")
    return {m: _run(synthetic_scene, root / m, m) for m in ("deepmotion_lstm", "emp")}


def _payload(path: Path) -> dict:
    return torch.load(path, weights_only=True)


def _edit(change: Callable[[dict], None]) -> Callable[[Path, dict[str, Path]], None]:
    def damage(last: Path, runs: dict[str, Path]) -> None:
        payload = _payload(last)
        change(payload)
        torch.save(payload, last)

    return damage


def _foreign_optimizer(payload: dict) -> None:
    model = build_model("emp", TINY["emp"])
    optimizer = torch.optim.Adadelta(model.parameters())
    model(torch.rand(2, 2, 721))[1].sum().backward()
    optimizer.step()
    payload["optimizer"] = optimizer.state_dict()


def _misshapen_optimizer(payload: dict) -> None:
    first = next(iter(payload["optimizer"]["state"].values()))
    first["square_avg"] = torch.zeros(3, 3, 3)


def _nan_weight(payload: dict) -> None:
    state = payload["model"]["state_dict"]
    name = next(k for k, v in state.items() if v.is_floating_point())
    state[name].view(-1)[0] = float("nan")


DAMAGES: dict[str, Callable[[Path, dict[str, Path]], None]] = {
    "garbage": lambda last, runs: last.write_bytes(b"\x80\x02garbage" * 50),
    "truncated": lambda last, runs: last.write_bytes(last.read_bytes()[:5000]),
    "a_best_pt": lambda last, runs: shutil.copyfile(last.parent / "best.pt", last),
    "another_methods_state": lambda last, runs: shutil.copyfile(runs["emp"] / "last.pt", last),
    "missing_fields": _edit(lambda p: p.pop("optimizer")),
    "model_not_a_dict": _edit(lambda p: p.update(model=3)),
    "nan_weights": _edit(_nan_weight),
    "another_networks_optimizer": _edit(_foreign_optimizer),
    "misshapen_optimizer": _edit(_misshapen_optimizer),
    "torch_rng": _edit(lambda p: p.update(torch_rng=torch.zeros(3, dtype=torch.uint8))),
    "numpy_rng": _edit(lambda p: p.update(numpy_rng={"bit_generator": "MT19937", "state": {}})),
    "epoch_as_text": _edit(lambda p: p.update(epoch="1")),
    "history_too_short": _edit(lambda p: p.update(history=[])),
    "best_epoch_out_of_range": _edit(lambda p: p.update(best_epoch=7)),
    "config_of_wrong_types": _edit(lambda p: p["config"].update(epochs="many")),
    "no_optimizer_after_an_epoch": _edit(lambda p: p.update(optimizer=None)),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
@pytest.mark.slow
def test_resume_from_a_damaged_or_foreign_last_pt_is_one_error_naming_it(
    runs: dict[str, Path],
    synthetic_dir: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture,
    monkeypatch: pytest.MonkeyPatch,
    damage: str,
) -> None:
    out = tmp_path / "run"
    shutil.copytree(runs["deepmotion_lstm"], out)
    last = out / "last.pt"
    DAMAGES[damage](last, runs)
    before = last.read_bytes()
    trained = []
    monkeypatch.setattr("deepmotion.training.train.train_epoch", lambda *a, **k: trained.append(1))
    argv = ["train", "--method", "deepmotion_lstm", "--data", str(synthetic_dir), "--out", str(out)]
    assert main([*argv, *FLAGS, "--resume", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and str(last) in err, err
    assert not trained and last.read_bytes() == before


@pytest.mark.slow
def test_an_undamaged_last_pt_resumes(
    runs: dict[str, Path], synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "run"
    shutil.copytree(runs["deepmotion_lstm"], out)
    argv = ["train", "--method", "deepmotion_lstm", "--data", str(synthetic_dir), "--out", str(out)]
    assert main([*argv, *FLAGS, "--resume", "--quiet"]) == 0, capsys.readouterr().err
    assert _payload(out / "last.pt")["epoch"] == 2
