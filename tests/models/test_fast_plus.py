"""deepmotion_plus's fast batch-1 step decides exactly as the network's own code: the same
headings and speeds (bit for bit) on random and on recorded ETH states, over several steps
with the state it keeps."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from deepmotion.benchmarks.inputs import state_observation
from deepmotion.models.fast import TracedStep, fast_inference, flush_denormals
from deepmotion.models.fast_plus import ColumnConv1d, FastPlus
from deepmotion.models.plus import PlusNet, circular_pad
from deepmotion.models.policy import NetworkPolicy
from deepmotion.simulator.constants import LIDAR_RANGE_M
from tests.models.plus_inputs import random_plus_net, random_plus_states


def _drive(policy, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The headings and speeds of ``policy`` on ``states`` one robot-step after the other (one
    episode: the state it keeps carries over)."""
    policy.reset(1)
    headings, speeds = [], []
    for s in states:
        action = policy.act(state_observation(s[None]))
        headings.append(action.heading_deg[0])
        speeds.append(action.speed_mps[0])
    return np.array(headings), np.array(speeds)


def _today(model: PlusNet) -> NetworkPolicy:
    """The policy as it ran before the fast batch-1 step: the traced network's own code."""
    policy = NetworkPolicy(model, "deepmotion_plus")
    policy.net = TracedStep(model, model)
    return policy


def _assert_same(model: PlusNet, states: np.ndarray) -> None:
    new_heading, new_speed = _drive(NetworkPolicy(model, "deepmotion_plus"), states)
    old_heading, old_speed = _drive(_today(model), states)
    plain_heading, plain_speed = _drive(NetworkPolicy(model, "p", fast=False), states)
    assert len(set(old_heading)) > 10 and np.ptp(old_speed) > 0.01  # the decisions vary
    np.testing.assert_array_equal(new_heading, old_heading)
    np.testing.assert_allclose(new_speed, old_speed, rtol=0, atol=1e-6)
    # in fact bit for bit (the same products and sums), as the eager network too
    np.testing.assert_array_equal(new_speed, old_speed)
    np.testing.assert_array_equal(plain_heading, old_heading)
    np.testing.assert_array_equal(plain_speed, old_speed)


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"slow_down": True, "follow_pace": True},
        {"pace_features": True, "view_range_m": None},
        {"goal_cone_deg": 90.0, "safety_weight": 1.0},
    ],
)
def test_the_fast_step_decides_as_the_network_on_random_states(changes: dict) -> None:
    _assert_same(random_plus_net(**changes), random_plus_states(60, seed=1))


def test_the_fast_step_decides_as_the_network_on_recorded_eth_states(seq_eth) -> None:
    from deepmotion.benchmarks.detour import recorded_states

    states = recorded_states(seq_eth, 150, range_m=LIDAR_RANGE_M, seed=0)
    _assert_same(random_plus_net(seed=3), states)


@pytest.mark.parametrize(
    ("in_channels", "out_channels", "kernel", "dilation", "stride", "width", "pad"),
    [
        (14, 64, 5, 1, 1, 90, 2),
        (64, 64, 5, 4, 1, 90, 8),
        (64, 3, 1, 1, 1, 90, 0),
        (32, 32, 5, 1, 2, 45, 2),
    ],
)
def test_a_column_convolution_is_the_padded_convolution_bit_for_bit(
    in_channels: int,
    out_channels: int,
    kernel: int,
    dilation: int,
    stride: int,
    width: int,
    pad: int,
) -> None:
    torch.manual_seed(0)
    conv = torch.nn.Conv1d(in_channels, out_channels, kernel, dilation=dilation, stride=stride)
    columns = ColumnConv1d(conv, width, pad)
    with torch.inference_mode(), flush_denormals():
        torch._C._set_mkldnn_enabled(False)  # as the policy runs batch 1
        try:
            for scale in (0.01, 1.0, 30.0):
                x = torch.randn(1, in_channels, width) * scale
                assert torch.equal(columns(x), conv(circular_pad(x, pad)))
        finally:
            torch._C._set_mkldnn_enabled(True)
    with pytest.raises(ValueError, match="runs inputs"):
        columns(torch.zeros(2, in_channels, width))


def test_other_batches_and_sequences_take_the_general_path() -> None:
    model = random_plus_net(seed=2)
    fast = fast_inference(model)
    assert isinstance(fast, FastPlus)
    states = torch.from_numpy(random_plus_states(5, seed=4))
    with torch.inference_mode():
        for got, want in zip(fast(states), model(states), strict=True):
            torch.testing.assert_close(got, want, rtol=0, atol=1e-5)
        logits, speed, hidden = fast(states[None])  # one sequence of five steps
    assert logits.shape == (1, 5, 360) and speed.shape == (1, 5) and hidden.shape[0] == 1
