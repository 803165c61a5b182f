"""Networks and states for the tests that compare a faster way of running ``deepmotion_plus``
with its own code (the traced batch-1 step, ONNX Runtime)."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from deepmotion.models.plus import PlusConfig, PlusNet


def random_plus_net(seed: int = 0, **changes) -> PlusNet:
    """The default-size network with random weights everywhere (the direction head too, which
    starts at zero), so that every input matters; one subnormal weight."""
    torch.manual_seed(seed)
    net = PlusNet(dataclasses.replace(PlusConfig(), **changes)).eval()
    with torch.no_grad():
        net.direction_head.weight.normal_(0.0, 0.2)
        net.direction_head.bias.normal_(0.0, 0.5)
        net.speed_head.weight.normal_(0.0, 0.5)
        net.speed_head.bias.fill_(1.0)
        net.trunk[1].weight[0, 0, 0] = torch.finfo(torch.float32).tiny / 8  # a subnormal
    return net


def random_plus_states(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    state = np.zeros((n, 2, 721), np.float32)
    state[:, :, :360] = rng.uniform(0.3, 12.0, (n, 2, 360))
    near = rng.random((n, 2, 360)) < 0.3  # people and walls close by
    state[:, :, :360][near] = rng.uniform(0.2, 2.0, int(near.sum()))
    state[np.arange(n), :, 360 + rng.integers(0, 360, n)] = 1.0
    state[:, :, 720] = rng.uniform(0.0, 25.0, (n, 1))
    return state
