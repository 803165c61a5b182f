"""The input-skip convolution stack cut in pieces (no autograd) gives the whole batch's features
bit for bit, and precise batch norm's shortened encoder gives the full encoder's statistics."""

from __future__ import annotations

import pytest
import torch

from deepmotion.models import base
from deepmotion.models.base import _skip_convs, run_input_skip_convs
from deepmotion.models.registry import build_model


def _same_bits(a: torch.Tensor, b: torch.Tensor) -> None:
    assert a.shape == b.shape and a.dtype == b.dtype
    assert torch.equal(a.contiguous().view(torch.int32), b.contiguous().view(torch.int32))


def _raw(steps: int, seed: int) -> torch.Tensor:
    """Scaled state rows (2 * steps, 1, 721): scans, a one-hot target direction, a distance."""
    g = torch.Generator().manual_seed(seed)
    raw = torch.rand(2 * steps, 1, 721, generator=g) * 3.0
    raw[:, :, 360:720] = 0.0
    raw[torch.arange(2 * steps), 0, 360 + torch.randint(0, 360, (2 * steps,), generator=g)] = 1.0
    return raw


@pytest.mark.parametrize("method", ["deepmotion_lstm", "deepmotion_conv", "grp"])
@pytest.mark.parametrize("steps", [1, 31, 32, 33, 63, 100, 257])
@pytest.mark.slow
def test_pieces_equal_the_whole_batch(method: str, steps: int) -> None:
    torch.manual_seed(0)
    model = build_model(method)
    activation = torch.relu if method == "grp" else torch.tanh
    raw = _raw(steps, seed=steps)
    with torch.no_grad():
        whole = _skip_convs(model.convs, raw, activation)
        pieces = run_input_skip_convs(model.convs, raw, activation)
    _same_bits(pieces, whole)


def test_odd_piece_sizes_are_never_one_row(monkeypatch) -> None:
    monkeypatch.setattr(base, "NO_GRAD_PIECE_ROWS", 32)
    torch.manual_seed(1)
    model = build_model("deepmotion_lstm")
    raw = _raw(40, seed=3)[:65]  # 65 rows: 32 + 33, not 32 + 32 + 1
    with torch.no_grad():
        _same_bits(
            run_input_skip_convs(model.convs, raw, torch.tanh),
            _skip_convs(model.convs, raw, torch.tanh),
        )


def test_autograd_takes_the_whole_batch() -> None:
    torch.manual_seed(2)
    model = build_model("deepmotion_lstm")
    raw = _raw(50, seed=4)
    h = run_input_skip_convs(model.convs, raw, torch.tanh)
    assert h.requires_grad
    with torch.no_grad():
        _same_bits(h.detach(), _skip_convs(model.convs, raw, torch.tanh))


def test_run_batch_norms_sets_the_statistics_of_the_full_encoder() -> None:
    torch.manual_seed(3)
    model = build_model("deepmotion_lstm")
    state = torch.rand(70, 2, 721) * 20.0
    stats = []
    for run in (model.encode, model.run_batch_norms):
        model.norm.reset_running_stats()
        model.train()
        with torch.no_grad():
            run(state)
        stats.append((model.norm.running_mean.clone(), model.norm.running_var.clone()))
    _same_bits(stats[0][0], stats[1][0])
    _same_bits(stats[0][1], stats[1][1])
