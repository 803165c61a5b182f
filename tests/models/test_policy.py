"""NetworkPolicy: headings from the argmax bin, state carried across steps, ended episodes."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from deepmotion.errors import DeepMotionError
from deepmotion.models.fast import flush_denormals
from deepmotion.models.policy import NetworkPolicy
from deepmotion.models.registry import METHODS, build_model
from deepmotion.simulator.policy import Observation, Policy
from deepmotion.simulator.replay import ReplayBatch
from tests.models.tiny import TINY


def _observation(state: np.ndarray, active: np.ndarray | None = None) -> Observation:
    n = state.shape[0]
    nan = np.full((n, 1, 2), np.nan)
    return Observation(
        state=state.astype(np.float32),
        robot_xy_m=np.zeros((n, 2)),
        robot_velocity_mps=np.zeros((n, 2)),
        goal_xy_m=np.ones((n, 2)),
        people_xy_m=nan,
        people_velocity_mps=nan,
        people_present=np.zeros((n, 1), bool),
        active=np.ones(n, bool) if active is None else active,
        step=0,
        dt_s=0.4,
        scene=None,  # type: ignore[arg-type]
        person_ids=np.arange(n),
    )


def _policy(method: str, **kw) -> NetworkPolicy:
    torch.manual_seed(0)
    return NetworkPolicy(build_model(method, TINY[method]), method, **kw)


def _state(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0, 30, (n, 2, 721)).astype(np.float32)


@pytest.mark.parametrize("method", METHODS)
def test_heading_is_the_argmax_bin_centre(method: str) -> None:
    policy = _policy(method)
    assert isinstance(policy, Policy)
    policy.reset(4)
    state = _state(4)
    action = policy.act(_observation(state))
    with torch.no_grad():
        logits, speed, _ = policy.model(torch.from_numpy(state))
    np.testing.assert_array_equal(action.heading_deg, logits.argmax(-1).numpy() + 0.5)
    np.testing.assert_allclose(action.speed_mps, np.maximum(speed.numpy(), 0), atol=1e-5)
    assert (action.speed_mps >= 0).all()


def test_lstm_state_is_carried_and_reset() -> None:
    policy = _policy("deepmotion_lstm", fast=False)
    state = _state(3)
    policy.reset(3)
    first = policy.model(torch.from_numpy(state))[0]
    policy.act(_observation(state))
    hidden_after_one = policy.hidden.clone()
    assert hidden_after_one.abs().sum() > 0
    policy.act(_observation(state))
    assert not torch.equal(policy.hidden, hidden_after_one)
    policy.reset(3)
    assert policy.hidden.abs().sum() == 0
    with torch.no_grad():
        np.testing.assert_array_equal(
            policy.act(_observation(state)).heading_deg, first.argmax(-1).numpy() + 0.5
        )


def test_ended_episodes_keep_their_state_and_do_not_crash() -> None:
    policy = _policy("deepmotion_lstm")
    policy.reset(3)
    policy.act(_observation(_state(3)))
    before = policy.hidden.clone()
    state = _state(3, seed=1)
    state[1] = np.nan  # an ended episode's observation is never read
    action = policy.act(_observation(state, np.array([True, False, True])))
    assert action.heading_deg[1] == 0 and action.speed_mps[1] == 0
    assert np.isfinite(action.heading_deg).all()
    torch.testing.assert_close(policy.hidden[1], before[1])
    assert not torch.equal(policy.hidden[0], before[0])
    none = policy.act(_observation(state, np.zeros(3, bool)))
    assert (none.speed_mps == 0).all()


def test_batch_size_must_match_reset() -> None:
    policy = _policy("grp")
    policy.reset(2)
    with pytest.raises(DeepMotionError, match="reset"):
        policy.act(_observation(_state(3)))


def test_drives_the_replay_simulator(synthetic_scene) -> None:
    policy = _policy("deepmotion_lstm")
    people = synthetic_scene.people[:3]
    batch = ReplayBatch(synthetic_scene, people)
    policy.reset(len(people))
    obs = batch.reset()
    steps = 0
    while not batch.done and steps < 30:
        obs = batch.step(policy.act(obs))
        steps += 1
    assert steps > 0 and len(batch.records()) == len(people)


def test_subnormal_weights_are_flushed_while_acting_and_change_no_action() -> None:
    tiny = torch.finfo(torch.float32).tiny
    with flush_denormals():
        with flush_denormals():
            assert float(torch.tensor([tiny / 4]) * 1.0) == 0.0
        assert float(torch.tensor([tiny / 4]) * 1.0) == 0.0  # the contexts nest
    assert float(torch.tensor([tiny / 4]) * 1.0) > 0.0  # set back to torch's default
    # A trained deepmotion_plus's dead weights: thousands of subnormal values.
    torch.manual_seed(0)
    model = build_model("deepmotion_plus", TINY["deepmotion_plus"]).eval()
    with torch.no_grad():
        for param in model.parameters():
            small = param.abs() < param.abs().median() / 4
            param[small] = tiny / 4
    policy = NetworkPolicy(model, "deepmotion_plus")
    policy.reset(6)
    state = _state(6, seed=2)
    action = policy.act(_observation(state))
    with torch.no_grad():
        logits, speed, _ = model(torch.from_numpy(state))
    np.testing.assert_array_equal(action.heading_deg, logits.argmax(-1).numpy() + 0.5)
    np.testing.assert_allclose(action.speed_mps, np.maximum(speed.numpy(), 0), atol=1e-5)
