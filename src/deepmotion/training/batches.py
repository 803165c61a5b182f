"""Mini-batches from :class:`~deepmotion.simulator.samples.Samples`, as torch tensors.

Non-recurrent networks learn from shuffled single steps; recurrent ones from whole tracks
(padded to the longest track of the batch, with their lengths, so the loss can be masked).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import torch

from deepmotion.simulator.samples import Samples


@dataclass(frozen=True)
class Batch:
    """``state`` (B, 2, 721) or (B, T, 2, 721); labels (B,) or (B, T); ``lengths`` (B,) or None."""

    state: torch.Tensor
    direction_bin: torch.Tensor
    speed_mps: torch.Tensor
    lengths: torch.Tensor | None = None

    @property
    def mask(self) -> torch.Tensor | None:
        if self.lengths is None:
            return None
        steps = self.state.shape[1]
        return torch.arange(steps)[None, :] < self.lengths[:, None]


def step_batch(samples: Samples, rows: np.ndarray) -> Batch:
    return Batch(
        state=torch.from_numpy(samples.states(rows)),
        direction_bin=torch.from_numpy(samples.direction_bin[rows]),
        speed_mps=torch.from_numpy(samples.speed_mps[rows]),
    )


def track_batch(samples: Samples, tracks: np.ndarray) -> Batch:
    """Tracks ``tracks`` padded with zeros to the longest of them."""
    lengths = samples.track_lengths()[tracks]
    steps = int(lengths.max())
    valid = np.arange(steps)[None, :] < lengths[:, None]
    rows = np.concatenate([np.arange(samples.offsets[k], samples.offsets[k + 1]) for k in tracks])
    state = np.zeros((len(tracks), steps, 2, samples.states(slice(0, 1)).shape[-1]), np.float32)
    bins = np.zeros((len(tracks), steps), np.int64)
    speed = np.zeros((len(tracks), steps), np.float32)
    state[valid] = samples.states(rows)
    bins[valid] = samples.direction_bin[rows]
    speed[valid] = samples.speed_mps[rows]
    return Batch(
        state=torch.from_numpy(state),
        direction_bin=torch.from_numpy(bins),
        speed_mps=torch.from_numpy(speed),
        lengths=torch.from_numpy(lengths.astype(np.int64)),
    )


def shuffled_batches(
    samples: Samples, batch_size: int, *, recurrent: bool, rng: np.random.Generator
) -> Iterator[Batch]:
    """One epoch of batches in a random order (steps, or whole tracks if ``recurrent``)."""
    n = samples.n_tracks if recurrent else len(samples)
    order = rng.permutation(n)
    for start in range(0, n, batch_size):
        chunk = order[start : start + batch_size]
        yield track_batch(samples, chunk) if recurrent else step_batch(samples, chunk)


def ordered_batches(samples: Samples, batch_size: int, *, recurrent: bool) -> Iterator[Batch]:
    """Batches in the stored order (evaluation)."""
    n = samples.n_tracks if recurrent else len(samples)
    for start in range(0, n, batch_size):
        chunk = np.arange(start, min(start + batch_size, n))
        yield track_batch(samples, chunk) if recurrent else step_batch(samples, chunk)
