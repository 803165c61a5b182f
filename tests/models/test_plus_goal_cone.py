"""deepmotion_plus's goal cone (PlusConfig.goal_cone_deg): the heading never leaves the cone
round the goal's bearing; inside it the decision is the one without the cone."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from deepmotion.errors import DeepMotionError
from deepmotion.models.plus import PlusConfig
from tests.models.test_plus import _net, _state


def _headings(net, states: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """World headings (degrees) and their angle from the goal's bearing in (-180, 180]."""
    with torch.no_grad():
        world, _, _ = net(states)
    heading = world.argmax(dim=-1).numpy() + 0.5
    goal_bin = states[:, 1, 360:720].argmax(dim=-1).numpy()
    return heading, (heading - goal_bin + 180.0) % 360.0 - 180.0


def _states(n: int = 64) -> torch.Tensor:
    rng = np.random.default_rng(3)
    return torch.cat([_state(rng, int(g)) for g in rng.integers(0, 360, n)])


def test_the_heading_stays_within_the_cone_which_the_free_network_leaves() -> None:
    states = _states()
    _, free = _headings(_net(), states)
    assert (np.abs(free) > 90).sum() >= 5  # random weights: many headings away from the goal
    for cone in (90.0, 30.0):
        _, coned = _headings(_net(goal_cone_deg=cone), states)
        assert (np.abs(coned) <= cone).all()


def test_inside_the_cone_nothing_changes() -> None:
    states = _states()
    heading, free = _headings(_net(), states)
    coned_heading, _ = _headings(_net(goal_cone_deg=120.0), states)
    inside = np.abs(free) <= 120.0
    assert inside.sum() >= 10
    np.testing.assert_array_equal(coned_heading[inside], heading[inside])
    # a cone of 180 degrees is every heading
    np.testing.assert_array_equal(_headings(_net(goal_cone_deg=180.0), states)[0], heading)


def test_a_cone_outside_0_to_180_is_refused() -> None:
    for bad in (0.0, -5.0, 181.0):
        with pytest.raises(DeepMotionError, match="goal_cone_deg"):
            PlusConfig(goal_cone_deg=bad)
