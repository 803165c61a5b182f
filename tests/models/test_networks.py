"""Every network: output shapes, gradients to every parameter, step == sequence, fast path."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from deepmotion.errors import DeepMotionError
from deepmotion.models.base import count_parameters
from deepmotion.models.fast import fast_inference
from deepmotion.models.registry import METHODS, PAPER_METHODS, build_model, default_config
from deepmotion.training.loss import imitation_loss
from tests.models.tiny import TINY


def _states(shape: tuple[int, ...], seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(*shape, 2, 721, generator=g) * 30.0
    x[..., 360:720] = 0.0
    bins = torch.randint(0, 360, shape, generator=g)
    x[..., 360:720].scatter_(-1, bins[..., None, None].expand(*shape, 2, 1), 1.0)
    return x


def _built(method: str, config=None, seed: int = 0) -> torch.nn.Module:
    torch.manual_seed(seed)
    return build_model(method, config)


@pytest.mark.parametrize("method", METHODS)
def test_default_network_output_shapes(method: str) -> None:
    model = _built(method).eval()
    with torch.no_grad():
        logits, speed, hidden = model(_states((3,)))
    assert logits.shape == (3, 360) and speed.shape == (3,)
    if method in ("deepmotion_lstm", "deepmotion_plus"):
        assert model.recurrent and hidden.shape == (3, *model.hidden_shape())
    else:
        assert not model.recurrent and hidden is None


@pytest.mark.parametrize("method", PAPER_METHODS)
def test_sequence_shapes_and_padding(method: str) -> None:
    model = _built(method, TINY[method])
    logits, speed, _ = model(_states((2, 5)), lengths=torch.tensor([5, 2]))
    assert logits.shape == (2, 5, 360) and speed.shape == (2, 5)
    assert torch.isfinite(logits).all() and torch.isfinite(speed).all()


@pytest.mark.parametrize("method", PAPER_METHODS)
def test_gradients_reach_every_parameter(method: str) -> None:
    model = _built(method, TINY[method]).train()
    x = _states((2, 4))
    bins = torch.randint(0, 360, (2, 4), generator=torch.Generator().manual_seed(1))
    logits, speed, _ = model(x, lengths=torch.tensor([4, 3]))
    mask = torch.tensor([[True] * 4, [True, True, True, False]])
    imitation_loss(logits, speed, bins, torch.full((2, 4), 1.2), 5.0, mask).backward()
    for name, p in model.named_parameters():
        assert p.grad is not None, name
        assert torch.isfinite(p.grad).all(), name
        assert p.grad.abs().sum() > 0, f"no gradient reaches {name}"


def test_recurrent_steps_match_the_sequence() -> None:
    model = _built("deepmotion_lstm", TINY["deepmotion_lstm"]).eval()
    x = _states((2, 6))
    with torch.no_grad():
        seq_logits, seq_speed, seq_hidden = model(x)
        hidden = None
        for t in range(6):
            logits, speed, hidden = model(x[:, t], hidden)
            torch.testing.assert_close(logits, seq_logits[:, t], atol=1e-5, rtol=1e-5)
            torch.testing.assert_close(speed, seq_speed[:, t], atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(hidden, seq_hidden)
    # the state matters: the same input after a history gives other outputs than from zero
    with torch.no_grad():
        fresh, _, _ = model(x[:, 5])
    assert not torch.allclose(fresh, seq_logits[:, 5])


def test_padding_does_not_change_valid_outputs() -> None:
    model = _built("deepmotion_lstm", TINY["deepmotion_lstm"]).eval()
    x = _states((1, 4))
    padded = torch.cat([x, torch.full((1, 3, 2, 721), 99.0)], dim=1)
    with torch.no_grad():
        a, _, _ = model(x)
        b, _, _ = model(padded, lengths=torch.tensor([4]))
    torch.testing.assert_close(a, b[:, :4])


@pytest.mark.parametrize("method", METHODS)
def test_fast_inference_matches(method: str) -> None:
    model = _built(method, TINY[method]).train()
    with torch.no_grad():
        model(_states((16,), seed=3))  # move the batch norm statistics off their defaults
    model.eval()
    fast = fast_inference(model)
    for batch in (1, 5):
        x = _states((batch,), seed=batch)
        hidden = model.initial_hidden(batch)
        if hidden is not None:
            hidden = torch.randn(hidden.shape, generator=torch.Generator().manual_seed(0))
        with torch.no_grad():
            expected, got = model(x, hidden), fast(x, hidden)
        for e, g in zip(expected, got, strict=True):
            if e is not None:
                torch.testing.assert_close(g, e, atol=1e-4, rtol=1e-4)


def test_default_sizes_are_the_documented_ones() -> None:
    lstm = default_config("deepmotion_lstm")
    assert lstm.n_conv_layers == 9 and lstm.conv_filters == 8 and lstm.kernel_size == 3
    assert default_config("deepmotion_conv").n_conv_layers > lstm.n_conv_layers
    assert default_config("emp").fc_sizes == (1024, 1024, 512)
    assert count_parameters(build_model("deepmotion_lstm")) > count_parameters(
        build_model("deepmotion_lstm", TINY["deepmotion_lstm"])
    )


def test_bad_method_or_config_is_a_clear_error() -> None:
    with pytest.raises(DeepMotionError, match="unknown method"):
        build_model("deepmotion_gru")
    with pytest.raises(DeepMotionError, match="recurrent"):
        build_model("deepmotion_conv", TINY["deepmotion_lstm"])
    with pytest.raises(DeepMotionError, match="GRPConfig"):
        build_model("grp", TINY["emp"])
    with pytest.raises(DeepMotionError, match="no field"):
        build_model("emp", {"filterz": 3})


def test_input_is_raw_metres_scaled_by_a_constant() -> None:
    """A 6 m LiDAR's empty beams look like near walls: the scale is fixed, not data-driven."""
    model = _built("deepmotion_conv", TINY["deepmotion_conv"]).eval()
    x30 = _states((1,))
    x30[..., :360] = 30.0
    x6 = x30.clone()
    x6[..., :360] = 6.0
    with torch.no_grad():
        assert not np.allclose(model(x30)[0].numpy(), model(x6)[0].numpy())
