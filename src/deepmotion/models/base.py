"""The interface shared by every network: per-step encoder, then a (possibly recurrent) head.

``forward(state, hidden=None, *, lengths=None) -> (direction_logits, speed_mps, hidden)``

* ``state`` is ``(B, 2, 721)`` (one step) or ``(B, T, 2, 721)`` (sequences), float32, raw metres
  (rows ``[z_{t-1}, tau_t]`` and ``[z_t, tau_t]``).
* ``direction_logits`` is ``(B, 360)`` or ``(B, T, 360)``: unnormalised log-probabilities of the
  1-degree direction bins (world frame, bin ``k`` covers ``[k, k + 1)`` degrees).
* ``speed_mps`` is ``(B,)`` or ``(B, T)`` in m/s (not clipped; the policy clips it at 0).
* ``hidden`` is the recurrent state, one tensor ``(B, *hidden_shape)`` for recurrent networks
  and ``None`` for the others; pass it back in at the next step.
* ``lengths`` (``(B,)`` int, sequences only) marks the valid prefix of each padded sequence: the
  per-step encoder, and so batch norm, sees only valid steps; outputs past a sequence's length are
  defined but meaningless (mask them out of the loss).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from deepmotion.simulator.encoding import N_BINS, STATE_WIDTH

SCAN_WIDTH = N_BINS  # the first 360 columns of a state row are a scan, in metres
DISTANCE_COLUMN = STATE_WIDTH - 1  # the last column is the distance to the goal, in metres


def input_scale(scale_per_m: float) -> torch.Tensor:
    """Per-column factors (721,) applied to the raw state: metres (scan, goal distance) times
    ``scale_per_m``, the one-hot target direction unchanged.

    A fixed constant, not a learned or data-derived normalisation, so a network trained with a
    30 m LiDAR still sees a 6 m LiDAR's empty beams as nearby walls (scans are raw metres,
    never divided by the range).
    """
    scale = torch.ones(STATE_WIDTH)
    scale[:SCAN_WIDTH] = scale_per_m
    scale[DISTANCE_COLUMN] = scale_per_m
    return scale


def input_skip_convs(n_layers: int, filters: int, kernel_size: int) -> nn.ModuleList:
    """Conv layers of ``filters`` (kernel x 1) filters, "same" padding, where every layer after
    the first also sees the raw input as one extra channel (the skip from the input of
    GRP and DeepMoTIon)."""
    return nn.ModuleList(
        nn.Conv1d(1 if i == 0 else filters + 1, filters, kernel_size, padding=kernel_size // 2)
        for i in range(n_layers)
    )


def run_input_skip_convs(
    convs: nn.ModuleList, raw: torch.Tensor, activation: Callable[[torch.Tensor], torch.Tensor]
) -> torch.Tensor:
    """Apply :func:`input_skip_convs` layers to ``raw`` (B, 1, W): (B, filters, W).

    Without autograd (evaluation, precise batch norm) a large batch goes through the stack in
    pieces of :data:`NO_GRAD_PIECE_ROWS` rows, each piece through all layers while it is still
    in the CPU's cache: oneDNN's convolution costs ~4x more per row on a batch of thousands of
    rows, whose every layer streams tens of megabytes through memory. The result is the same,
    bit for bit (tests/models/test_conv_pieces.py): each row's convolution does not depend on
    the other rows of the batch (as long as a piece has 2 rows or more: oneDNN is not used for
    one row), and pieces start at multiples of 32 rows, so the activation's vectorised loop
    splits every piece's elements exactly as it splits the whole batch's. With more than one
    torch thread the batch is split among threads instead, so it is not cut in pieces.
    """
    rows = raw.shape[0]
    if torch.is_grad_enabled() or rows <= NO_GRAD_PIECE_ROWS or torch.get_num_threads() != 1:
        return _skip_convs(convs, raw, activation)
    out = raw.new_empty((rows, convs[-1].out_channels, raw.shape[-1]))
    for lo in range(0, rows, NO_GRAD_PIECE_ROWS):
        hi = min(lo + NO_GRAD_PIECE_ROWS, rows)
        if rows - hi == 1:  # never leave a last piece of one row
            hi = rows
        out[lo:hi] = _skip_convs(convs, raw[lo:hi], activation)
        if hi == rows:
            break
    return out


# Rows per piece of a no-autograd pass through the input-skip convolutions (a multiple of 32).
NO_GRAD_PIECE_ROWS = 64


def _skip_convs(
    convs: nn.ModuleList, raw: torch.Tensor, activation: Callable[[torch.Tensor], torch.Tensor]
) -> torch.Tensor:
    h = activation(convs[0](raw))
    for conv in convs[1:]:
        h = activation(conv(torch.cat([h, raw], dim=1)))
    return h


class SeededDropout(nn.Module):
    """Dropout whose mask is drawn from an explicit ``torch.Generator`` (set by the trainer).

    With no generator set it draws from torch's default generator, like ``nn.Dropout``.
    """

    def __init__(self, p: float):
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f"dropout probability must be in [0, 1), got {p}")
        self.p = p
        self.generator: torch.Generator | None = None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0.0:
            return x
        keep = torch.empty_like(x).bernoulli_(1.0 - self.p, generator=self.generator)
        return x * keep / (1.0 - self.p)

    def extra_repr(self) -> str:
        return f"p={self.p}"


class StateNetwork(nn.Module):
    """Base class: subclasses define ``encode`` (per step) and ``decode`` (over time)."""

    recurrent: bool = False

    def encode(self, state: torch.Tensor) -> torch.Tensor:
        """Per-step features (N, F) of states (N, 2, 721)."""
        raise NotImplementedError

    def decode(
        self, features: torch.Tensor, hidden: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """Logits (B, T, 360), speed (B, T) and the new hidden state from features (B, T, F)."""
        raise NotImplementedError

    def run_batch_norms(self, state: torch.Tensor) -> None:
        """Run the per-step encoder on states (N, 2, 721) as far as its batch norms reach, for
        :func:`deepmotion.training.batchnorm.recompute_batch_norm` (which reads only their
        statistics). By default the whole :meth:`encode`; a network whose last batch norm is
        followed by costly layers stops there."""
        self.encode(state)

    def hidden_shape(self) -> tuple[int, ...] | None:
        """Shape of one episode's recurrent state, or None for non-recurrent networks."""
        return None

    def initial_hidden(self, batch: int) -> torch.Tensor | None:
        """The recurrent state at the start of ``batch`` episodes (zeros), or None."""
        shape = self.hidden_shape()
        if shape is None:
            return None
        param = next(self.parameters())
        return torch.zeros((batch, *shape), dtype=param.dtype, device=param.device)

    def set_speed_bias(self, speed_mps: float) -> None:
        """Start the speed output at ``speed_mps`` (the trainer uses the mean training speed)."""
        layer, index = self.speed_output()
        with torch.no_grad():
            layer.bias[index] = speed_mps

    def speed_output(self) -> tuple[nn.Linear, int]:
        """The linear layer whose output ``index`` is the speed."""
        raise NotImplementedError

    def set_dropout_generator(self, generator: torch.Generator | None) -> None:
        """Draw every dropout mask of this network from ``generator``."""
        for module in self.modules():
            if isinstance(module, SeededDropout):
                module.generator = generator

    def forward(
        self,
        state: torch.Tensor,
        hidden: torch.Tensor | None = None,
        *,
        lengths: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        if state.dim() == 3:
            if lengths is not None:
                raise ValueError("lengths is for sequences (B, T, 2, 721), not single steps")
            logits, speed, hidden = self.decode(self.encode(state)[:, None], hidden)
            return logits[:, 0], speed[:, 0], hidden
        if state.dim() != 4:
            raise ValueError(
                f"expected a state (B, 2, 721) or (B, T, 2, 721), got {tuple(state.shape)}"
            )
        batch, steps = state.shape[:2]
        if lengths is None:
            features = self.encode(state.reshape(batch * steps, *state.shape[2:]))
            features = features.reshape(batch, steps, -1)
        else:
            valid = torch.arange(steps, device=state.device)[None, :] < lengths[:, None]
            encoded = self.encode(state[valid])
            features = encoded.new_zeros((batch, steps, encoded.shape[-1]))
            features[valid] = encoded
        return self.decode(features, hidden)


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


class InferenceWrapper(nn.Module):
    """A faster module with the outputs of the network it wraps, ``self.model`` (set by the
    subclass): its recurrent state is that network's."""

    model: StateNetwork

    def hidden_shape(self) -> tuple[int, ...] | None:
        return self.model.hidden_shape()

    def initial_hidden(self, batch: int) -> torch.Tensor | None:
        return self.model.initial_hidden(batch)
