"""Precise batch-norm statistics: recomputed over the training steps after every epoch."""

from __future__ import annotations

import numpy as np
import torch

from deepmotion.models.base import StateNetwork
from deepmotion.simulator.samples import Samples


@torch.no_grad()
def recompute_batch_norm(model: StateNetwork, samples: Samples, chunk_steps: int = 1024) -> None:
    """Set every batch norm's running statistics to those of ``samples`` ("precise BN").

    Training updates the running statistics by an exponential average of per-batch statistics;
    a batch of a few whole tracks is far from the population (a track keeps one direction and
    one neighbourhood), and evaluating with those averages cost the LSTM network most of its
    accuracy (29.7 % -> 2.8 % between two epochs on ETH; 10 % vs 42 % with the statistics
    recomputed over the training steps). Runs the per-step encoder over ``samples`` in chunks of
    ``chunk_steps`` steps, in the stored order (deterministic), and sets the plain average of
    the chunks' statistics. Restores the model's train/eval mode. Only as much of the encoder
    runs as its batch norms need (:meth:`StateNetwork.run_batch_norms`).
    """
    norms = [m for m in model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    if not norms or len(samples) < 2:
        return
    was_training = model.training
    model.eval()
    momenta = [m.momentum for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # cumulative average
        m.train()
    for start in range(0, len(samples), chunk_steps):
        rows = np.arange(start, min(start + chunk_steps, len(samples)))
        if len(rows) >= 2:
            model.run_batch_norms(torch.from_numpy(samples.states(rows)))
    for m, momentum in zip(norms, momenta, strict=True):
        m.momentum = momentum
    model.train(was_training)
