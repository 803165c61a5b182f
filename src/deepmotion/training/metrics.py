"""Open-loop figures of a network on labelled samples: loss, direction accuracy, speed error."""

from __future__ import annotations

import numpy as np
import torch

from deepmotion.models.base import StateNetwork
from deepmotion.simulator.encoding import N_BINS
from deepmotion.simulator.samples import Samples
from deepmotion.training.batches import ordered_batches
from deepmotion.training.loss import imitation_loss

ACCURACY_TOLERANCE_DEG = 10.0


def circular_bin_error(
    predicted: np.ndarray, label: np.ndarray, n_bins: int = N_BINS
) -> np.ndarray:
    """Smallest distance in bins between two bin indices on the circle (0 .. n_bins / 2)."""
    diff = np.mod(np.asarray(predicted) - np.asarray(label), n_bins)
    return np.minimum(diff, n_bins - diff)


@torch.no_grad()
def evaluate_samples(
    model: StateNetwork,
    samples: Samples,
    *,
    sigma_bins: float,
    batch_steps: int = 1024,
    batch_tracks: int = 64,
) -> dict[str, float]:
    """Mean loss, fraction of steps whose argmax direction is within +/-10 degrees of the label,
    and mean absolute speed error (m/s), with the recorded states as inputs (teacher forcing;
    recurrent networks run over whole tracks from a zero state). Eval mode; restores the mode."""
    was_training = model.training
    model.eval()
    losses, weights, errors, speed_errors = [], [], [], []
    recurrent = model.recurrent
    size = batch_tracks if recurrent else batch_steps
    for batch in ordered_batches(samples, size, recurrent=recurrent):
        logits, speed, _ = model(batch.state, lengths=batch.lengths)
        mask = batch.mask
        loss = imitation_loss(logits, speed, batch.direction_bin, batch.speed_mps, sigma_bins, mask)
        if mask is not None:
            logits, speed = logits[mask], speed[mask]
            bins, true_speed = batch.direction_bin[mask], batch.speed_mps[mask]
        else:
            bins, true_speed = batch.direction_bin, batch.speed_mps
        losses.append(float(loss))
        weights.append(len(bins))
        errors.append(circular_bin_error(logits.argmax(-1).numpy(), bins.numpy()))
        speed_errors.append(np.abs(speed.numpy() - true_speed.numpy()))
    model.train(was_training)
    all_errors = np.concatenate(errors)
    return {
        "loss": float(np.average(losses, weights=weights)),
        "direction_acc_10deg": float(np.mean(all_errors <= ACCURACY_TOLERANCE_DEG)),
        "direction_error_deg": float(np.mean(all_errors)),
        "speed_mae_mps": float(np.mean(np.concatenate(speed_errors))),
        "n_steps": int(len(all_errors)),
    }
