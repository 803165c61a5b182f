"""Generalized Reactive Planner (Groshev et al. 2017) in our setting.

Input: the same 2 x 721 state (observation concatenated with target), metre columns scaled by a
fixed ``input_scale_per_m``. A stack of ``n_conv_layers`` convolutions of ``conv_filters``
(3 x 1) filters, ReLU, each fed the previous output concatenated with the raw input (the skip
from the input, as in DeepMoTIon, which took it from GRP); then per output (direction, speed) a
specialised conv layer of ``branch_filters`` filters and fully connected layers
``fc_size -> dense_size -> output``. No LSTM, no batch norm, no dropout (GRP has none).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from deepmotion.errors import DeepMotionError
from deepmotion.models.base import StateNetwork, input_scale, input_skip_convs, run_input_skip_convs
from deepmotion.simulator.encoding import N_BINS, STATE_WIDTH


@dataclass(frozen=True)
class GRPConfig:
    """Sizes of a GRP network."""

    n_conv_layers: int = 6
    conv_filters: int = 16
    kernel_size: int = 3
    branch_filters: int = 4
    fc_size: int = 256
    dense_size: int = 128
    input_scale_per_m: float = 0.1

    def __post_init__(self) -> None:
        sizes = (
            self.n_conv_layers,
            self.conv_filters,
            self.branch_filters,
            self.fc_size,
            self.dense_size,
        )
        if min(sizes) <= 0 or self.kernel_size <= 0 or self.kernel_size % 2 == 0:
            raise DeepMotionError(
                f"GRPConfig needs positive sizes and an odd kernel_size; got {self}"
            )


class _Branch(nn.Module):
    def __init__(self, config: GRPConfig):
        super().__init__()
        self.conv = nn.Conv1d(
            config.conv_filters + 1,
            config.branch_filters,
            config.kernel_size,
            padding=config.kernel_size // 2,
        )
        self.fc = nn.Linear(2 * config.branch_filters * STATE_WIDTH, config.fc_size)

    def forward(self, h: torch.Tensor, raw: torch.Tensor, n: int) -> torch.Tensor:
        x = torch.relu(self.conv(torch.cat([h, raw], dim=1)))
        return torch.relu(self.fc(x.reshape(n, -1)))


class GRPNet(StateNetwork):
    recurrent = False

    def __init__(self, config: GRPConfig | None = None):
        super().__init__()
        self.config = config = config or GRPConfig()
        self.register_buffer("scale", input_scale(config.input_scale_per_m), persistent=False)
        self.convs = input_skip_convs(config.n_conv_layers, config.conv_filters, config.kernel_size)
        self.direction_branch = _Branch(config)
        self.speed_branch = _Branch(config)
        self.direction_head = nn.Sequential(
            nn.Linear(config.fc_size, config.dense_size),
            nn.ReLU(),
            nn.Linear(config.dense_size, N_BINS),
        )
        self.speed_head = nn.Sequential(
            nn.Linear(config.fc_size, config.dense_size), nn.ReLU(), nn.Linear(config.dense_size, 1)
        )

    def encode(self, state: torch.Tensor) -> torch.Tensor:
        x = state * self.scale
        n = x.shape[0]
        raw = x.reshape(n * 2, 1, STATE_WIDTH)
        h = run_input_skip_convs(self.convs, raw, torch.relu)
        return torch.cat([self.direction_branch(h, raw, n), self.speed_branch(h, raw, n)], dim=1)

    def speed_output(self) -> tuple[nn.Linear, int]:
        return self.speed_head[-1], 0

    def decode(
        self, features: torch.Tensor, hidden: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        direction, speed = features.split(self.config.fc_size, dim=-1)
        return self.direction_head(direction), self.speed_head(speed)[..., 0], None
