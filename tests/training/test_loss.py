"""The Gaussian direction target and the imitation loss."""

from __future__ import annotations

import math

import pytest
import torch

from deepmotion.training.loss import gaussian_direction_target, imitation_loss


@pytest.mark.slow
def test_gaussian_target_is_normalised_and_peaks_at_the_label() -> None:
    bins = torch.tensor([0, 17, 180, 359])
    for sigma in (1.0, 5.0, 10.0):
        target = gaussian_direction_target(bins, sigma)
        assert target.shape == (4, 360)
        torch.testing.assert_close(target.sum(dim=1), torch.ones(4))
        assert torch.equal(target.argmax(dim=1), bins)
        assert (target >= 0).all()


def test_gaussian_target_is_circular() -> None:
    target = gaussian_direction_target(torch.tensor([0, 359]), 5.0)
    # label 0: bins 359 and 1 are both one bin away
    torch.testing.assert_close(target[0, 359], target[0, 1])
    torch.testing.assert_close(target[0, 355], target[0, 5])
    # label 359 is label 0 shifted by -1 around the circle
    torch.testing.assert_close(target[1], torch.roll(target[0], -1))
    # the value one sigma away relative to the peak is exp(-1/2)
    assert target[0, 5] / target[0, 0] == pytest.approx(math.exp(-0.5), rel=1e-5)


def test_loss_is_speed_mse_plus_cross_entropy() -> None:
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(6, 360, generator=g)
    speed_pred = torch.rand(6, generator=g)
    bins = torch.randint(0, 360, (6,), generator=g)
    speed = torch.rand(6, generator=g) * 2
    target = gaussian_direction_target(bins, 3.0)
    expected = ((speed_pred - speed) ** 2).mean() - (target * torch.log_softmax(logits, -1)).sum(
        -1
    ).mean()
    torch.testing.assert_close(imitation_loss(logits, speed_pred, bins, speed, 3.0), expected)
    # a perfect direction distribution leaves only the entropy of the target
    target = gaussian_direction_target(bins, 30.0)  # wide: no bin underflows to 0
    perfect = imitation_loss(torch.log(target), speed, bins, speed, 30.0)
    entropy = -(target * torch.log(target)).sum(-1).mean()
    torch.testing.assert_close(perfect, entropy)


def test_mask_drops_padded_steps() -> None:
    logits = torch.zeros(1, 3, 360)
    bins = torch.zeros(1, 3, dtype=torch.long)
    speed_pred = torch.tensor([[1.0, 1.0, 50.0]])
    speed = torch.ones(1, 3)
    mask = torch.tensor([[True, True, False]])
    loss = imitation_loss(logits, speed_pred, bins, speed, 5.0, mask)
    torch.testing.assert_close(loss, torch.tensor(math.log(360.0)))
