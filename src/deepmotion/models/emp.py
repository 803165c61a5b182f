"""End-to-end Motion Planning (Pfeiffer et al. 2017), the authors' layer list.

Input: the 2 x 360 scan pair (``z_{t-1}``, ``z_t``) as two channels, metres scaled by a fixed
``input_scale_per_m``. Conv ``filters`` (kernel 7, stride 3, no padding), batch norm, ReLU,
max-pool 3; two residual blocks (conv k3, BN, ReLU, conv k3, BN, add the skip, ReLU);
average-pool 3; flatten; concatenate the target (361, distance scaled) here; fully connected
``fc_sizes`` with ReLU; one linear output layer of 360 direction logits + 1 speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from deepmotion.errors import DeepMotionError
from deepmotion.models.base import SCAN_WIDTH, StateNetwork, input_scale
from deepmotion.simulator.encoding import N_BINS, TARGET_SIZE


@dataclass(frozen=True)
class EMPConfig:
    """Sizes of an EMP network."""

    filters: int = 64
    first_kernel: int = 7
    first_stride: int = 3
    pool: int = 3
    fc_sizes: tuple[int, ...] = (1024, 1024, 512)
    input_scale_per_m: float = 0.1

    def __post_init__(self) -> None:
        object.__setattr__(self, "fc_sizes", tuple(int(s) for s in self.fc_sizes))
        if (
            min(self.filters, self.first_kernel, self.first_stride, self.pool) <= 0
            or not self.fc_sizes
        ):
            raise DeepMotionError(f"EMPConfig needs positive sizes and fc layers; got {self}")

    def conv_length(self) -> int:
        """Length of the feature map after the average pool (13 by default)."""
        n = (SCAN_WIDTH - self.first_kernel) // self.first_stride + 1
        return (n // self.pool) // self.pool


class _ResidualBlock(nn.Module):
    def __init__(self, filters: int):
        super().__init__()
        self.conv1 = nn.Conv1d(filters, filters, 3, padding=1)
        self.bn1 = nn.BatchNorm1d(filters)
        self.conv2 = nn.Conv1d(filters, filters, 3, padding=1)
        self.bn2 = nn.BatchNorm1d(filters)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.relu(self.bn1(self.conv1(x)))
        return torch.relu(self.bn2(self.conv2(y)) + x)


class EMPNet(StateNetwork):
    recurrent = False

    def __init__(self, config: EMPConfig | None = None):
        super().__init__()
        self.config = config = config or EMPConfig()
        if config.conv_length() <= 0:
            raise DeepMotionError(f"EMPConfig leaves no features after pooling: {config}")
        self.register_buffer("scale", input_scale(config.input_scale_per_m), persistent=False)
        self.conv = nn.Conv1d(2, config.filters, config.first_kernel, stride=config.first_stride)
        self.bn = nn.BatchNorm1d(config.filters)
        self.pool = nn.MaxPool1d(config.pool)
        self.blocks = nn.Sequential(_ResidualBlock(config.filters), _ResidualBlock(config.filters))
        self.avg = nn.AvgPool1d(config.pool)
        layers: list[nn.Module] = []
        width = config.filters * config.conv_length() + TARGET_SIZE
        for size in config.fc_sizes:
            layers += [nn.Linear(width, size), nn.ReLU()]
            width = size
        self.fc = nn.Sequential(*layers)
        self.out = nn.Linear(width, N_BINS + 1)

    def encode(self, state: torch.Tensor) -> torch.Tensor:
        x = state * self.scale
        scans = x[:, :, :SCAN_WIDTH]  # (N, 2, 360): channels z_{t-1}, z_t
        h = self.pool(torch.relu(self.bn(self.conv(scans))))
        h = self.avg(self.blocks(h))
        return torch.cat([h.flatten(1), x[:, 1, SCAN_WIDTH:]], dim=1)

    def speed_output(self) -> tuple[nn.Linear, int]:
        return self.out, N_BINS

    def decode(
        self, features: torch.Tensor, hidden: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        out = self.out(self.fc(features))
        return out[..., :N_BINS], out[..., N_BINS], None
