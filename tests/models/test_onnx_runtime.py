"""deepmotion_plus run by ONNX Runtime (``load_policy(..., runtime="onnx")``) decides as the
PyTorch path: the same headings, speeds and the state it keeps within 1e-6, on random and on
recorded ETH states, one robot and several, under several decision settings; without ONNX
Runtime installed, one line saying how to install it."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest
import torch

pytest.importorskip("onnxruntime")
pytest.importorskip("onnx")

from deepmotion.benchmarks.inputs import state_observation
from deepmotion.errors import DeepMotionError
from deepmotion.models.checkpoint import load_policy, save_checkpoint
from deepmotion.models.detour import DetourPolicy
from deepmotion.models.fast import fast_inference, flush_denormals, small_batch_context
from deepmotion.models.onnx_runtime import MISSING, OnnxNetworkPolicy
from deepmotion.models.plus import PlusNet
from deepmotion.models.policy import NetworkPolicy
from deepmotion.simulator.constants import LIDAR_RANGE_M
from deepmotion.simulator.policy import Observation
from tests.models.plus_inputs import random_plus_net, random_plus_states

PLUS = "deepmotion_plus"
# Decision scores: the network's log-probabilities within 1e-6 (relative to 1 + |score|);
# where the clearance penalty acts (SCORE_PER_M * safety_weight per metre of clearance short
# of the margin) the float32 rounding of the clearance's squared distances is multiplied by it.
SCORE_RTOL = 1e-6


def _drive(policy, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Headings, speeds and the state kept after each step of one episode over ``states``."""
    policy.reset(1)
    headings, speeds, kept = [], [], []
    for s in states:
        action = policy.act(state_observation(s[None]))
        headings.append(action.heading_deg[0])
        speeds.append(action.speed_mps[0])
        kept.append(np.asarray(policy.hidden, dtype=np.float32).copy())
    return np.array(headings), np.array(speeds), np.array(kept)


def _assert_close(model: PlusNet, states: np.ndarray) -> None:
    torch_heading, torch_speed, torch_kept = _drive(NetworkPolicy(model, PLUS), states)
    onnx_heading, onnx_speed, onnx_kept = _drive(OnnxNetworkPolicy(model, PLUS, PLUS), states)
    assert len(set(torch_heading)) > 10 and np.ptp(torch_speed) > 0.01  # the decisions vary
    np.testing.assert_array_equal(onnx_heading, torch_heading)
    np.testing.assert_allclose(onnx_speed, torch_speed, rtol=0, atol=1e-6)
    np.testing.assert_allclose(onnx_kept, torch_kept, rtol=0, atol=1e-6)


def _scores(model: PlusNet, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The decision scores of PyTorch's step and ONNX Runtime's on the same inputs (the state
    kept from PyTorch's step fed to both)."""
    net = fast_inference(model)
    onnx = OnnxNetworkPolicy(model, PLUS, PLUS).steps
    hidden = model.initial_hidden(1)
    got, want = [], []
    for s in states:
        with torch.inference_mode(), small_batch_context(1), flush_denormals():
            scores, _, new_hidden = net(torch.from_numpy(s[None].copy()), hidden)
        got.append(onnx(s[None], hidden.numpy())[0][0])
        want.append(scores.numpy()[0])
        hidden = new_hidden
    return np.array(got), np.array(want)


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"follow_pace": True, "safety_weight": 1.0},
        {"goal_cone_deg": 90.0},
        {"slow_down": True, "safety_weight": 0.0},
    ],
)
def test_onnx_runtime_decides_as_torch_on_random_states(changes: dict) -> None:
    _assert_close(random_plus_net(**changes), random_plus_states(60, seed=1))


def test_onnx_runtime_decides_as_torch_on_recorded_eth_states(seq_eth) -> None:
    from deepmotion.benchmarks.detour import recorded_states

    states = recorded_states(seq_eth, 150, range_m=LIDAR_RANGE_M, seed=0)
    _assert_close(random_plus_net(seed=3), states)
    _assert_close(
        random_plus_net(seed=4, follow_pace=True, goal_cone_deg=90.0, safety_weight=1.0), states
    )


def test_the_scores_are_the_log_probabilities_within_1e6_without_the_penalty() -> None:
    got, want = _scores(random_plus_net(seed=5, safety_weight=0.0), random_plus_states(40, seed=2))
    np.testing.assert_allclose(got, want, rtol=SCORE_RTOL, atol=SCORE_RTOL)


def test_with_the_penalty_the_scores_differ_by_its_rounding_only() -> None:
    model = random_plus_net(seed=6)
    got, want = _scores(model, random_plus_states(40, seed=3))
    penalised = np.abs(
        want - _scores(random_plus_net(seed=6, safety_weight=0.0), random_plus_states(40, 3))[1]
    )
    assert penalised.max() > 1.0  # the penalty acts on these states
    # 30 per metre of clearance: a few float32 roundings of squared distances of metres
    np.testing.assert_allclose(got, want, rtol=0, atol=model.config.safety_weight * 10 * 1e-5)


def _observation(states: np.ndarray, active: np.ndarray) -> Observation:
    return dataclasses.replace(state_observation(states), active=active)


def test_several_robots_with_ended_episodes_keep_their_state() -> None:
    model = random_plus_net(seed=7, slow_down=True)
    states = random_plus_states(3 * 8, seed=5).reshape(8, 3, 2, 721)
    actives = [np.array(a, bool) for a in ([1, 1, 1], [1, 0, 1], [0, 0, 1], [1, 1, 1])]
    torch_policy, onnx_policy = NetworkPolicy(model, PLUS), OnnxNetworkPolicy(model, PLUS, PLUS)
    torch_policy.reset(3)
    onnx_policy.reset(3)
    for step, s in enumerate(states):
        observation = _observation(s, actives[step % len(actives)])
        want, got = torch_policy.act(observation), onnx_policy.act(observation)
        np.testing.assert_array_equal(got.heading_deg, want.heading_deg)
        np.testing.assert_allclose(got.speed_mps, want.speed_mps, rtol=0, atol=1e-6)
        np.testing.assert_allclose(onnx_policy.hidden, torch_policy.hidden.numpy(), atol=1e-6)
        assert np.all(got.heading_deg[~observation.active] == 0)
    with pytest.raises(DeepMotionError, match="reset"):
        onnx_policy.act(state_observation(states[0, :2]))


def test_load_policy_runs_the_checkpoint_in_onnx_runtime_behind_its_detour(tmp_path) -> None:
    model = random_plus_net(seed=8)
    path = save_checkpoint(tmp_path / "best.pt", model, model.config)
    policy = load_policy(path, runtime="onnx")
    assert isinstance(policy, DetourPolicy) and isinstance(policy.policy, OnnxNetworkPolicy)
    assert not list(tmp_path.glob("*.onnx"))  # exported in memory, nothing written
    states = random_plus_states(20, seed=6)
    torch_heading, torch_speed, _ = _drive(load_policy(path).policy, states)
    onnx_heading, onnx_speed, _ = _drive(policy.policy, states)
    np.testing.assert_array_equal(onnx_heading, torch_heading)
    np.testing.assert_allclose(onnx_speed, torch_speed, rtol=0, atol=1e-6)
    with pytest.raises(DeepMotionError, match="runtime must be one of torch, onnx"):
        load_policy(path, runtime="tensorrt")


def test_without_onnxruntime_the_onnx_runtime_is_refused_in_one_line(tmp_path, monkeypatch) -> None:
    model = random_plus_net(seed=9)
    path = save_checkpoint(tmp_path / "best.pt", model, model.config)
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # import onnxruntime -> ImportError
    with pytest.raises(DeepMotionError) as err:
        load_policy(path, runtime="onnx")
    assert str(err.value) == MISSING and "\n" not in MISSING
    assert "pip install 'deepmotion[onnx]'" in MISSING
    load_policy(path)  # the torch runtime needs none


@pytest.mark.parametrize("method", ["deepmotion_lstm", "emp"])
def test_the_paper_networks_run_in_onnx_runtime_too(method: str) -> None:
    from deepmotion.models.registry import build_model
    from tests.models.tiny import TINY

    torch.manual_seed(0)
    model = build_model(method, TINY[method]).eval()
    states = random_plus_states(30, seed=7)
    torch_policy, onnx_policy = (
        NetworkPolicy(model, method),
        OnnxNetworkPolicy(model, method, method),
    )
    for policy in (torch_policy, onnx_policy):
        policy.reset(1)
    for s in states:
        want = torch_policy.act(state_observation(s[None]))
        got = onnx_policy.act(state_observation(s[None]))
        np.testing.assert_array_equal(got.heading_deg, want.heading_deg)
        np.testing.assert_allclose(got.speed_mps, want.speed_mps, rtol=0, atol=1e-6)
    assert (onnx_policy.hidden is None) == (method == "emp")


def test_the_onnx_runtime_leaves_the_flush_to_zero_switch_as_it_was() -> None:
    tiny = torch.finfo(torch.float32).tiny

    def flushing() -> bool:
        return float(torch.tensor([tiny / 4]) * 1.0) == 0.0

    assert not flushing()
    policy = OnnxNetworkPolicy(random_plus_net(seed=10), PLUS, PLUS)  # making the sessions
    policy.reset(1)
    policy.act(state_observation(random_plus_states(1, seed=8)))  # and running one
    assert not flushing()  # later computations of the process keep their subnormals
