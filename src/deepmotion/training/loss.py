"""The imitation loss of DeepMoTIon (the paper's eq. 3).

``MSE(speed) + cross-entropy(Gaussian around the true direction bin, predicted softmax)``. The
Gaussian is circular (bin 359 is next to bin 0) and normalised to sum 1 over the bins.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from deepmotion.simulator.encoding import N_BINS


def gaussian_direction_target(
    bins: torch.Tensor, sigma_bins: float, n_bins: int = N_BINS
) -> torch.Tensor:
    """Soft targets (B, n_bins): ``exp(-d^2 / 2 sigma^2)`` normalised, ``d`` the circular
    distance in bins from label ``bins`` (B,). ``sigma_bins`` is in bins (degrees for 360)."""
    if sigma_bins <= 0:
        raise ValueError(f"sigma_bins must be > 0, got {sigma_bins}")
    grid = torch.arange(n_bins, device=bins.device)
    diff = torch.remainder(grid[None, :] - bins.reshape(-1, 1), n_bins)
    distance = torch.minimum(diff, n_bins - diff).to(torch.float32)
    weights = torch.exp(-0.5 * (distance / sigma_bins) ** 2)
    return weights / weights.sum(dim=1, keepdim=True)


def imitation_loss(
    logits: torch.Tensor,
    speed_pred: torch.Tensor,
    bins: torch.Tensor,
    speed: torch.Tensor,
    sigma_bins: float,
    mask: torch.Tensor | None = None,
) -> torch.Tensor:
    """Mean over samples of ``(v - v_hat)^2 + H(gaussian(bins), softmax(logits))``.

    ``logits`` (..., 360), ``speed_pred``/``speed`` (...) in m/s, ``bins`` (...) int. With
    ``mask`` (...) bool, only the masked-in samples count (padded sequences).
    """
    logits = logits.reshape(-1, logits.shape[-1])
    speed_pred, bins, speed = speed_pred.reshape(-1), bins.reshape(-1), speed.reshape(-1)
    if mask is not None:
        keep = mask.reshape(-1)
        logits, speed_pred, bins, speed = logits[keep], speed_pred[keep], bins[keep], speed[keep]
    target = gaussian_direction_target(bins, sigma_bins, logits.shape[-1])
    cross_entropy = -(target * F.log_softmax(logits, dim=-1)).sum(dim=-1)
    return (F.mse_loss(speed_pred, speed, reduction="none") + cross_entropy).mean()
