"""DeepMoTIon (Hamandi et al. 2019): the LSTM network and its Conv variant.

Per step (the encoder, shared by both outputs):

1. the raw state (2 x 721, metres) is scaled by a fixed ``input_scale_per_m`` on metre columns;
2. ``n_conv_layers`` convolutions of ``conv_filters`` (3 x 1) filters, stride 1, zero "same"
   padding, tanh. The 2 x 721 state is a one-channel 721 x 2 image and each (3 x 1) filter
   slides along the 721 axis of each row. Every layer after the first gets the raw input as an
   extra channel (the skip connection from the input, as in GRP);
3. flatten (``2 * conv_filters * 721`` features, 11 536 by default), batch norm, dropout;
4. re-feed the raw target ``tau_t`` (361 values, distance scaled as in 1.), not normalised:
   in a batch of whole tracks the one-hot columns have degenerate batch statistics (a track
   keeps nearly one direction), and the target is bounded already;
5. a shared linear bottleneck of ``projection_rank`` outputs (0 = none). It is a rank-r
   factorisation of the two LSTMs' input weights (``W_ih = U V`` with V shared), not an extra
   non-linear layer: the plain design multiplies the ~11.9k features by two 4H x 11.9k matrices
   every step, which dominates the cost (see ``docs/models.md``).

Then two branches (direction: 360 logits; speed: 1 value in m/s), each
``LSTM(lstm_size) -> dense(dense_size), ReLU -> linear``. With ``target_to_output`` (default) the
raw target is re-fed once more, through a linear map (initialised at zero) added to each
branch's output: the paper re-feeds it "after the convolutional layers ... due to its direct
correlation to the velocity direction", and this direct path is what lets the direction branch
learn "walk at the goal" early (without it, the networks stay far below the 70 % that walking
straight at the goal scores on ETH after several epochs; see ``docs/models.md``).

The Conv variant (``recurrent=False``) replaces each LSTM by a dense layer of the same width
(ReLU) and, by default, has two more conv layers (11) to make up the depth, as the paper's
DeepMoTIon_Conv does.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from deepmotion.errors import DeepMotionError
from deepmotion.models.base import (
    SCAN_WIDTH,
    SeededDropout,
    StateNetwork,
    input_scale,
    input_skip_convs,
    run_input_skip_convs,
)
from deepmotion.simulator.encoding import N_BINS, STATE_WIDTH, TARGET_SIZE


@dataclass(frozen=True)
class DeepMotionConfig:
    """Sizes of a DeepMoTIon network. Lengths in the input are metres times ``input_scale_per_m``."""

    recurrent: bool = True
    n_conv_layers: int = 9
    conv_filters: int = 8
    kernel_size: int = 3
    projection_rank: int = 128
    lstm_size: int = 128
    dense_size: int = 64
    dropout: float = 0.2
    input_scale_per_m: float = 0.1
    target_to_output: bool = True

    def __post_init__(self) -> None:
        positive = ("n_conv_layers", "conv_filters", "kernel_size", "lstm_size", "dense_size")
        bad = [name for name in positive if getattr(self, name) <= 0]
        if bad or self.kernel_size % 2 == 0 or self.projection_rank < 0:
            raise DeepMotionError(
                f"DeepMotionConfig needs positive {', '.join(positive)}, an odd kernel_size and "
                f"projection_rank >= 0 (0 = no bottleneck); got {self}"
            )
        if not 0.0 <= self.dropout < 1.0:
            raise DeepMotionError(f"DeepMotionConfig.dropout must be in [0, 1), got {self.dropout}")


class DeepMotionNet(StateNetwork):
    """DeepMoTIon; ``config.recurrent`` chooses the LSTM network or the Conv variant."""

    def __init__(self, config: DeepMotionConfig | None = None):
        super().__init__()
        self.config = config = config or DeepMotionConfig()
        self.recurrent = config.recurrent
        self.register_buffer("scale", input_scale(config.input_scale_per_m), persistent=False)
        self.convs = input_skip_convs(config.n_conv_layers, config.conv_filters, config.kernel_size)
        n_conv = 2 * config.conv_filters * STATE_WIDTH
        self.norm = nn.BatchNorm1d(n_conv)
        n_features = n_conv + TARGET_SIZE
        self.dropout = SeededDropout(config.dropout)
        if config.projection_rank:
            self.projection: nn.Module = nn.Linear(n_features, config.projection_rank, bias=False)
            n_features = config.projection_rank
        else:
            self.projection = nn.Identity()
        self.n_features = n_features
        size = config.lstm_size
        if config.recurrent:
            self.direction_rnn = nn.LSTM(n_features, size, batch_first=True)
            self.speed_rnn = nn.LSTM(n_features, size, batch_first=True)
        else:
            self.direction_rnn = nn.Sequential(nn.Linear(n_features, size), nn.ReLU())
            self.speed_rnn = nn.Sequential(nn.Linear(n_features, size), nn.ReLU())
        self.direction_head = nn.Sequential(
            nn.Linear(size, config.dense_size), nn.ReLU(), nn.Linear(config.dense_size, N_BINS)
        )
        self.speed_head = nn.Sequential(
            nn.Linear(size, config.dense_size), nn.ReLU(), nn.Linear(config.dense_size, 1)
        )
        if config.target_to_output:  # the raw target straight into both outputs, linearly
            self.direction_skip = nn.Linear(TARGET_SIZE, N_BINS, bias=False)
            self.speed_skip = nn.Linear(TARGET_SIZE, 1, bias=False)
            nn.init.zeros_(self.direction_skip.weight)
            nn.init.zeros_(self.speed_skip.weight)

    def encode(self, state: torch.Tensor) -> torch.Tensor:
        x = state * self.scale
        h = self._conv_features(x)
        target = x[:, 1, SCAN_WIDTH:]
        z = torch.cat([self.dropout(self.norm(h)), target], dim=1)
        z = self.projection(z)
        return torch.cat([z, target], dim=1) if self.config.target_to_output else z

    def _conv_features(self, x: torch.Tensor) -> torch.Tensor:
        """The flattened convolution features (N, 2 * filters * 721) of scaled states x."""
        n = x.shape[0]
        raw = x.reshape(n * 2, 1, STATE_WIDTH)
        return run_input_skip_convs(self.convs, raw, torch.tanh).reshape(n, -1)

    def run_batch_norms(self, state: torch.Tensor) -> None:
        # The batch norm is the encoder's only one: the dropout, the target and the projection
        # after it (a 11.9k x 128 matrix product per step) are not needed for its statistics.
        self.norm(self._conv_features(state * self.scale))

    def hidden_shape(self) -> tuple[int, ...] | None:
        # [h_direction, c_direction, h_speed, c_speed]
        return (4, self.config.lstm_size) if self.recurrent else None

    def speed_output(self) -> tuple[nn.Linear, int]:
        return self.speed_head[-1], 0

    def decode(
        self, features: torch.Tensor, hidden: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        target = None
        if self.config.target_to_output:
            features, target = features[..., : self.n_features], features[..., self.n_features :]
        if not self.recurrent:
            direction = self.direction_rnn(features)
            speed = self.speed_rnn(features)
            new_hidden = None
        else:
            if hidden is None:
                hidden = self.initial_hidden(features.shape[0])
            h = hidden.transpose(0, 1).contiguous()  # (4, B, H)
            direction, (hd, cd) = self.direction_rnn(features, (h[0:1], h[1:2]))
            speed, (hs, cs) = self.speed_rnn(features, (h[2:3], h[3:4]))
            new_hidden = torch.cat([hd, cd, hs, cs], dim=0).transpose(0, 1)
        logits, speed = self.direction_head(direction), self.speed_head(speed)
        if target is not None:
            logits = logits + self.direction_skip(target)
            speed = speed + self.speed_skip(target)
        return logits, speed[..., 0], new_hidden
