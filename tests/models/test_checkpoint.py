"""Checkpoints rebuild their own model; bad files are clear errors naming the file."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch

from deepmotion.data.split import Split
from deepmotion.errors import DeepMotionError
from deepmotion.models.checkpoint import load_checkpoint, load_policy, save_checkpoint
from deepmotion.models.policy import NetworkPolicy
from deepmotion.models.registry import METHODS, build_model
from tests.models.tiny import TINY

SPLIT = Split(seed=3, train_fraction=2 / 3, train=(("a", 1), ("a", 2)), test=(("b", 7),))


def _trained_like(method: str) -> torch.nn.Module:
    torch.manual_seed(0)
    model = build_model(method, TINY[method]).train()
    with torch.no_grad():  # batch-norm statistics that differ from the defaults
        model(torch.rand(8, 2, 721) * 20)
    return model.eval()


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.slow
def test_save_then_load_gives_identical_outputs(method: str, tmp_path: Path) -> None:
    model = _trained_like(method)
    path = save_checkpoint(
        tmp_path / "m.pt", model, TINY[method], {"epochs": 3}, SPLIT, {"epoch": 2}
    )
    loaded, meta = load_checkpoint(path)
    assert meta.method == method and meta.model_config == TINY[method]
    assert meta.split == SPLIT and meta.run_config == {"epochs": 3} and meta.extra == {"epoch": 2}
    assert not loaded.training
    x = torch.rand(3, 4, 2, 721) * 20
    with torch.no_grad():
        for a, b in zip(model(x), loaded(x), strict=True):
            if a is not None:
                assert torch.equal(a, b)
    assert not list(tmp_path.glob(".*tmp")), "atomic write left a temporary file"


def test_load_policy_is_named_by_method(tmp_path: Path) -> None:
    path = save_checkpoint(tmp_path / "m.pt", _trained_like("grp"), TINY["grp"])
    policy = load_policy(path)
    assert isinstance(policy, NetworkPolicy) and policy.name == "grp"


def test_missing_checkpoint(tmp_path: Path) -> None:
    with pytest.raises(DeepMotionError, match="no such checkpoint") as err:
        load_checkpoint(tmp_path / "nope.pt")
    assert err.value.file == str(tmp_path / "nope.pt")


def test_corrupt_checkpoint(tmp_path: Path) -> None:
    path = save_checkpoint(tmp_path / "m.pt", _trained_like("emp"), TINY["emp"])
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(DeepMotionError, match="not a readable checkpoint") as err:
        load_checkpoint(path)
    assert err.value.file == str(path)
    (tmp_path / "text.pt").write_text("hello")
    with pytest.raises(DeepMotionError):
        load_checkpoint(tmp_path / "text.pt")


def test_incompatible_checkpoint(tmp_path: Path) -> None:
    model = _trained_like("deepmotion_lstm")
    path = save_checkpoint(tmp_path / "m.pt", model, TINY["deepmotion_lstm"])
    payload = torch.load(path, weights_only=True)
    payload["model_config"]["lstm_size"] = 5  # weights no longer fit
    torch.save(payload, tmp_path / "bad_size.pt")
    with pytest.raises(DeepMotionError, match="incompatible") as err:
        load_checkpoint(tmp_path / "bad_size.pt")
    assert "bad_size.pt" in str(err.value)
    payload["model_config"] = {"no_such_field": 1}
    torch.save(payload, tmp_path / "bad_field.pt")
    with pytest.raises(DeepMotionError, match="incompatible"):
        load_checkpoint(tmp_path / "bad_field.pt")
    payload["version"] = 99
    torch.save(payload, tmp_path / "future.pt")
    with pytest.raises(DeepMotionError, match="version"):
        load_checkpoint(tmp_path / "future.pt")
    torch.save({"weights": torch.zeros(2)}, tmp_path / "other.pt")
    with pytest.raises(DeepMotionError, match="not a deepmotion checkpoint"):
        load_checkpoint(tmp_path / "other.pt")


def test_a_plus_checkpoint_from_before_the_view_range_keeps_its_full_view(tmp_path: Path) -> None:
    """``deepmotion_plus`` checkpoints written before ``view_range_m`` existed saw the whole
    scan: loaded, they still do, whatever today's default is."""
    config = dataclasses.replace(TINY["deepmotion_plus"], view_range_m=6.0)
    path = save_checkpoint(tmp_path / "m.pt", _trained_like("deepmotion_plus"), config)
    payload = torch.load(path, weights_only=True)
    assert payload["model_config"]["view_range_m"] == 6.0
    del payload["model_config"]["view_range_m"]
    torch.save(payload, tmp_path / "old.pt")
    _, meta = load_checkpoint(tmp_path / "old.pt")
    assert meta.model_config.view_range_m is None
    assert meta.model_config == dataclasses.replace(config, view_range_m=None)
    _, meta = load_checkpoint(path)
    assert meta.model_config.view_range_m == 6.0
