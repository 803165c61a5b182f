"""The Gymnasium environment: API conformance, determinism, episode ends, reward and info."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from deepmotion.data.scene import load_scene  # noqa: E402
from deepmotion.envs import ENV_ID, CrowdReplayEnv, RewardConfig, to_state  # noqa: E402
from deepmotion.errors import DeepMotionError  # noqa: E402
from deepmotion.simulator.config import SimConfig  # noqa: E402
from tests.helpers import metric_homography, write_scene  # noqa: E402


@pytest.fixture
def corridor(tmp_path):
    """An empty 10 m x 4 m map: person 1 walks (1, 1) -> (5, 1); person 2 stands at (3, 1)
    from frame 0 to 40 (in the robot's way); person 3 stands far away at (8, 3)."""
    occupied = np.zeros((40, 100), dtype=bool)
    rows = [(f, 1, 1.0 + 0.4 * i, 1.0) for i, f in enumerate(range(0, 110, 10))]
    rows += [(f, 2, 3.0, 1.0) for f in range(0, 50, 10)]
    rows += [(f, 3, 8.0, 3.0) for f in range(0, 200, 10)]
    return load_scene(
        write_scene(tmp_path / "corridor", occupied, metric_homography(0.1, 40), rows)
    )


def _toward_goal(info, speed_mps):
    offset = info["goal_xy_m"] - info["robot_xy_m"]
    return np.array([np.degrees(np.arctan2(offset[1], offset[0])) % 360.0, speed_mps], np.float32)


@pytest.mark.slow
def test_check_env_passes_for_both_observation_modes(synthetic_scene):
    for mode in ("dict", "state"):
        env = CrowdReplayEnv(synthetic_scene, observation=mode, render_mode="rgb_array")
        with warnings.catch_warnings():
            # Gymnasium recommends a [-1, 1] action box; ours is in physical units on purpose.
            warnings.filterwarnings("ignore", message=".*symmetric and normalized.*")
            warnings.filterwarnings("ignore", message=".*alternative render modes.*")
            check_env(env)


def test_make_by_id_and_spaces(synthetic_dir):
    env = gymnasium.make(ENV_ID, scene=str(synthetic_dir))
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert obs["scans_m"].shape == (2, 360) and obs["scans_m"].dtype == np.float32
    np.testing.assert_array_equal(obs["scans_m"][0], obs["scans_m"][1])  # z_0 twice at t = 0
    assert obs["target_direction"].sum() == 1.0
    np.testing.assert_allclose(obs["target_distance_m"][0], info["distance_to_goal_m"], rtol=1e-6)
    state = to_state(obs)
    assert state.shape == (2, 721)
    env_state = CrowdReplayEnv(load_scene(synthetic_dir), observation="state")
    raw, _ = env_state.reset(options={"person_id": info["person_id"]})
    np.testing.assert_array_equal(raw, state)
    env.close()


def _rollout(seed, scene, n_steps=30):
    env = CrowdReplayEnv(scene)
    action_rng = np.random.default_rng(123)
    obs, info = env.reset(seed=seed)
    out = [(obs["scans_m"].copy(), info["person_id"], info["robot_xy_m"].copy())]
    for _ in range(n_steps):
        action = np.array([action_rng.uniform(0, 360), action_rng.uniform(0, 2.5)], np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs["scans_m"].copy(), reward, info["robot_xy_m"].copy(), info["contacts"]))
        if terminated or truncated:
            break
    return out


@pytest.mark.slow
def test_same_seed_same_rollout(synthetic_scene):
    a, b = _rollout(7, synthetic_scene), _rollout(7, synthetic_scene)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)
    persons = {_rollout(s, synthetic_scene, n_steps=0)[0][1] for s in range(8)}
    assert len(persons) > 1  # the seed does choose the person


def test_terminates_at_goal_with_reward_and_contacts(corridor):
    env = CrowdReplayEnv(corridor, reward=RewardConfig(goal_bonus=10.0, contact_penalty=1.0))
    _, info = env.reset(seed=0, options={"person_id": 1})
    assert info["person_id"] == 1 and info["frame"] == 0
    np.testing.assert_allclose(info["robot_xy_m"], [1.0, 1.0])
    assert info["distance_to_goal_m"] == pytest.approx(4.0)
    assert info["gap_m"] == pytest.approx(2.0 - 0.4)  # person 2 at 2 m, two radii of 0.2 m
    total, steps = 0.0, 0
    terminated = truncated = False
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(_toward_goal(info, 2.0))
        total += reward
        steps += 1
    # 0.8 m per step: 4 m take 5 steps; the robot passes through person 2 (one contact event).
    assert terminated and not truncated and steps == 5
    assert info["step"] == 5 and info["frame"] == 50
    assert info["contacts"] == 1 and info["wall_contacts"] == 0
    assert total == pytest.approx(4.0 - 1.0 + 10.0, abs=1e-6)
    with pytest.raises(DeepMotionError, match="reset"):
        env.step(np.array([0.0, 1.0], np.float32))


def test_truncates_at_max_steps(corridor):
    env = CrowdReplayEnv(corridor, config=SimConfig(max_steps=7), reward=None)
    _, info = env.reset(options={"person_id": 1})
    flags = []
    for _ in range(7):
        _, reward, terminated, truncated, info = env.step(np.array([180.0, 0.0], np.float32))
        flags.append((terminated, truncated))
        assert reward == 0.0
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])
    np.testing.assert_allclose(info["robot_xy_m"], [1.0, 1.0])  # it never moved
    assert info["frame"] == 70  # person 2 left at frame 40; person 3 stands at (8, 3)
    assert info["gap_m"] == pytest.approx(np.hypot(7.0, 2.0) - 0.4)


def test_bad_inputs_are_clear_errors(corridor):
    with pytest.raises(DeepMotionError, match="observation"):
        CrowdReplayEnv(corridor, observation="pixels")
    with pytest.raises(DeepMotionError, match="does not route"):
        CrowdReplayEnv(corridor, config=SimConfig(route=True))
    env = CrowdReplayEnv(corridor)
    with pytest.raises(DeepMotionError, match="reset"):
        env.step(np.zeros(2, np.float32))
    with pytest.raises(DeepMotionError, match="no person 99"):
        env.reset(options={"person_id": 99})
    with pytest.raises(DeepMotionError, match="cannot start"):
        env.reset(options={"person_id": 2})  # never moves: start == goal
    env.reset(options={"person_id": 1})
    with pytest.raises(DeepMotionError, match="shape"):
        env.step(np.zeros(3, np.float32))
    assert set(env.people) == {1}  # 2 and 3 stand still: not usable
    with pytest.raises(DeepMotionError, match="no usable person"):
        CrowdReplayEnv(corridor, people=[2, 3])


@pytest.mark.slow
def test_render_rgb_array(corridor):
    env = CrowdReplayEnv(corridor, render_mode="rgb_array")
    _, info = env.reset(options={"person_id": 1})
    first = env.render()
    env.step(_toward_goal(info, 1.0))
    second = env.render()
    assert first.ndim == 3 and first.shape[2] == 3 and first.dtype == np.uint8
    assert first.shape == second.shape and (first != second).any()


@pytest.mark.parametrize("bad", [1.7, "1", True, float("nan")])
def test_reset_requires_an_integral_person_id(corridor, bad):
    env = CrowdReplayEnv(corridor)
    with pytest.raises(DeepMotionError, match="integral person id") as err:
        env.reset(options={"person_id": bad})
    assert repr(bad) in str(err.value)
    with pytest.raises(DeepMotionError, match="integral person id"):
        CrowdReplayEnv(corridor, people=[bad])


@pytest.mark.parametrize("good", [1, np.int64(1), np.int32(1), 1.0, np.float32(1.0)])
def test_reset_accepts_ints_numpy_ints_and_whole_floats(corridor, good):
    _, info = CrowdReplayEnv(corridor).reset(options={"person_id": good})
    assert info["person_id"] == 1 and type(info["person_id"]) is int
