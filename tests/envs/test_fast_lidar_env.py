"""The fast LiDAR caster in the environments (``lidar_caster="fast"``, a ``make_vec`` keyword)
and in the simulator, the exact one staying the default (and out of the recorded config)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from deepmotion.envs import ENV_ID, CrowdReplayEnv, CrowdReplayVectorEnv  # noqa: E402
from deepmotion.errors import DeepMotionError  # noqa: E402
from deepmotion.simulator.config import SimConfig  # noqa: E402
from deepmotion.simulator.replay import ReplayBatch  # noqa: E402


def _scans(vec, steps: int = 4) -> np.ndarray:
    """The current scans of every slot over a few steps of walking straight at the goal."""
    obs, infos = vec.reset(seed=7)
    out = [obs["scans_m"][:, 1]]
    for _ in range(steps):
        offset = infos["goal_xy_m"] - infos["robot_xy_m"]
        heading = np.degrees(np.arctan2(offset[:, 1], offset[:, 0])) % 360.0
        actions = np.stack([heading, np.full(len(heading), 1.2)], axis=1)
        obs, _, _, _, infos = vec.step(actions)
        out.append(obs["scans_m"][:, 1])
    return np.stack(out)


def test_make_vec_takes_the_fast_caster(ewap_root) -> None:
    scene = str(ewap_root / "seq_hotel")
    fast = gymnasium.make_vec(ENV_ID, num_envs=6, scene=scene, lidar_caster="fast")
    exact = gymnasium.make_vec(ENV_ID, num_envs=6, scene=scene)
    assert isinstance(fast.unwrapped, CrowdReplayVectorEnv)
    a, b = _scans(fast), _scans(exact)
    assert fast.unwrapped._cohorts[0].batch.lidar.caster == "fast"
    assert exact.unwrapped._cohorts[0].batch.lidar.caster == "exact"
    error = np.abs(a - b)
    assert (error > 0).any()  # the fast table was used ...
    assert np.mean(error <= 0.01) >= 0.97  # ... and kept its bound
    fast.close()
    exact.close()


def test_single_env_and_replay_batch_take_it_and_refuse_unknown_casters(seq_hotel) -> None:
    env = CrowdReplayEnv(seq_hotel, lidar_caster="fast")
    env.reset(seed=0)
    assert env.batch.lidar.caster == "fast"
    assert CrowdReplayEnv(seq_hotel).lidar_caster == "exact"
    with pytest.raises(DeepMotionError, match="caster must be one of"):
        CrowdReplayVectorEnv(2, seq_hotel, lidar_caster="approximate")
    with pytest.raises(DeepMotionError, match="caster must be one of"):
        ReplayBatch(seq_hotel, seq_hotel.usable_people[:2], lidar_caster="")


def test_the_recorded_sim_config_has_no_caster() -> None:
    # results.json records dataclasses.asdict(SimConfig): the default tables stay as they were.
    assert not any("caster" in key for key in dataclasses.asdict(SimConfig()))
    assert SimConfig().lidar.caster == "exact"
