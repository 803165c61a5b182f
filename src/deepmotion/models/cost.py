"""Size and cost of a network: parameters and multiply-adds per step (one state, batch 1).

Multiply-adds count the convolutions, linear layers and LSTM matrix products (``4H (I + H)``
per step); element-wise operations, batch norm and pooling are left out (they are < 1 %).
"""

from __future__ import annotations

import torch
from torch import nn

from deepmotion.models.base import StateNetwork, count_parameters
from deepmotion.simulator.encoding import STATE_WIDTH


def multiply_adds_per_step(model: StateNetwork) -> int:
    """Multiply-adds of one forward step on one state (the network in eval mode)."""
    total = 0

    def conv_hook(module: nn.Conv1d, inputs: tuple, output: torch.Tensor) -> None:
        nonlocal total
        k = module.kernel_size[0] * module.in_channels // module.groups
        total += output.numel() * k

    def linear_hook(module: nn.Linear, inputs: tuple, output: torch.Tensor) -> None:
        nonlocal total
        total += output.numel() * module.in_features

    def lstm_hook(module: nn.LSTM, inputs: tuple, output: tuple) -> None:
        nonlocal total
        steps = inputs[0].shape[0] * inputs[0].shape[1]
        total += steps * 4 * module.hidden_size * (module.input_size + module.hidden_size)

    handles = []
    for m in model.modules():
        if isinstance(m, nn.Conv1d):
            handles.append(m.register_forward_hook(conv_hook))
        elif isinstance(m, nn.Linear):
            handles.append(m.register_forward_hook(linear_hook))
        elif isinstance(m, nn.LSTM):
            handles.append(m.register_forward_hook(lstm_hook))
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            model(torch.zeros(1, 2, STATE_WIDTH))
    finally:
        for h in handles:
            h.remove()
        model.train(was_training)
    return total


def model_cost(model: StateNetwork) -> dict[str, int]:
    return {
        "parameters": count_parameters(model),
        "multiply_adds_per_step": multiply_adds_per_step(model),
    }
