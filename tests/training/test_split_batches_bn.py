"""Direct tests of the split, the batch builders and the precise batch-norm statistics."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from deepmotion.data.scene import Scene
from deepmotion.data.split import Split, split_people
from deepmotion.errors import DeepMotionError
from deepmotion.models.registry import build_model
from deepmotion.simulator.samples import build_samples
from deepmotion.training.batches import ordered_batches, step_batch, track_batch
from deepmotion.training.train import recompute_batch_norm
from tests.models.tiny import TINY


def test_split_is_seeded_disjoint_and_covers_every_usable_person(synthetic_scene: Scene) -> None:
    a = split_people([synthetic_scene], seed=3)
    b = split_people([synthetic_scene], seed=3)
    c = split_people([synthetic_scene], seed=4)
    assert a == b and a != c
    assert not set(a.train) & set(a.test)
    usable = {(synthetic_scene.name, p) for p in synthetic_scene.people}
    assert set(a.train) | set(a.test) == usable
    assert len(a.train) == round(2 / 3 * len(usable))
    assert Split.from_json(a.to_json()) == a


def test_split_leaves_out_single_position_people(synthetic_scene: Scene) -> None:
    tracks = dict(synthetic_scene.tracks)
    lone = max(tracks) + 1
    first = tracks[min(tracks)]
    tracks[lone] = type(first)(lone, first.frames[:1], first.xy_m[:1], first.velocity_mps[:1])
    scene = Scene(
        name="with_lone",
        folder=synthetic_scene.folder,
        dt_s=synthetic_scene.dt_s,
        frame_step=synthetic_scene.frame_step,
        tracks=tracks,
        obstacle_map=synthetic_scene.obstacle_map,
    )
    split = split_people([scene], seed=0)
    assert ("with_lone", lone) not in set(split.train) | set(split.test)


def test_split_needs_two_people(synthetic_scene: Scene) -> None:
    pid = synthetic_scene.people[0]
    scene = Scene(
        name="one",
        folder=synthetic_scene.folder,
        dt_s=synthetic_scene.dt_s,
        frame_step=synthetic_scene.frame_step,
        tracks={pid: synthetic_scene.track(pid)},
        obstacle_map=synthetic_scene.obstacle_map,
    )
    with pytest.raises(DeepMotionError, match="two people"):
        split_people([scene])


def test_step_and_track_batches_hold_the_samples(synthetic_scene: Scene) -> None:
    samples = build_samples(synthetic_scene, synthetic_scene.people[:5])
    rows = np.array([3, 0, 7])
    batch = step_batch(samples, rows)
    assert batch.lengths is None and batch.mask is None
    np.testing.assert_array_equal(batch.state.numpy(), samples.states(rows))
    np.testing.assert_array_equal(batch.direction_bin.numpy(), samples.direction_bin[rows])

    tracks = np.array([2, 0])
    tb = track_batch(samples, tracks)
    lengths = samples.track_lengths()[tracks]
    assert tb.state.shape[:2] == (2, lengths.max())
    np.testing.assert_array_equal(tb.lengths.numpy(), lengths)
    for k, track in enumerate(tracks):
        lo, hi = samples.offsets[track], samples.offsets[track + 1]
        n = hi - lo
        np.testing.assert_array_equal(tb.state[k, :n].numpy(), samples.states(slice(lo, hi)))
        np.testing.assert_array_equal(tb.speed_mps[k, :n].numpy(), samples.speed_mps[lo:hi])
        assert tb.mask[k].sum() == n
        assert torch.all(tb.state[k, n:] == 0)
    # ordered batches cover every step exactly once, in order
    seen = np.concatenate(
        [b.speed_mps.numpy() for b in ordered_batches(samples, 4, recurrent=False)]
    )
    np.testing.assert_array_equal(seen, samples.speed_mps)


def test_recompute_batch_norm_sets_the_population_statistics(synthetic_scene: Scene) -> None:
    torch.manual_seed(0)
    model = build_model("deepmotion_conv", TINY["deepmotion_conv"])
    samples = build_samples(synthetic_scene, synthetic_scene.people[:6])
    model.norm.running_mean.fill_(5.0)
    recompute_batch_norm(model, samples, chunk_steps=7)
    # The population statistics of the features batch norm sees, computed directly.
    with torch.no_grad():
        x = torch.from_numpy(samples.states()) * model.scale
        n = x.shape[0]
        from deepmotion.models.base import run_input_skip_convs

        h = run_input_skip_convs(model.convs, x.reshape(n * 2, 1, -1), torch.tanh).reshape(n, -1)
    # Chunks of 7 steps, in the stored order: the plain average of the chunk means and of
    # the chunk variances (unbiased), as a cumulative batch-norm average gives.
    chunks = [h[i : i + 7] for i in range(0, n, 7) if len(h[i : i + 7]) >= 2]
    mean = torch.stack([c.mean(0) for c in chunks]).mean(0)
    var = torch.stack([c.var(0, unbiased=True) for c in chunks]).mean(0)
    np.testing.assert_allclose(model.norm.running_mean.numpy(), mean.numpy(), atol=1e-5)
    np.testing.assert_allclose(model.norm.running_var.numpy(), var.numpy(), atol=1e-5)
    assert abs(float(model.norm.running_mean.mean()) - 5.0) > 1.0  # the stale value is gone
    assert model.training  # the mode it had before is restored
