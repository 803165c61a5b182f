"""The people-blind simulator (``SimConfig(lidar_sees_people=False)``, rows ``METHOD@blind``):
the scans hold the static map only, and the people are still there to bump into."""

from __future__ import annotations

import numpy as np
import pytest

from deepmotion.data.scene import Scene
from deepmotion.evaluation.baselines import make_baseline
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.encoding import N_BINS
from deepmotion.simulator.lidar import scene_walls
from deepmotion.simulator.raycast import cast_beams
from deepmotion.simulator.replay import ReplayBatch


def static_scans(scene: Scene, xy_m: np.ndarray, config: SimConfig) -> np.ndarray:
    """Scans of the static map alone at ``xy_m`` (N, 2), cast directly against the wall discs."""
    walls = scene_walls(scene)
    return cast_beams(
        xy_m, walls.centres_m, walls.radii_m, None, config.n_beams, config.lidar_range_m
    )


@pytest.mark.slow
def test_blind_scans_hold_no_person_and_people_still_count(synthetic_scene: Scene) -> None:
    ids = synthetic_scene.usable_people[:16]
    blind_config = SimConfig(lidar_sees_people=False, max_steps=40)
    blind = ReplayBatch(synthetic_scene, ids, blind_config)
    seeing = ReplayBatch(synthetic_scene, ids, SimConfig(max_steps=40))
    # A policy that never reads the scans, so both batches take the same steps.
    policy = make_baseline("straight_line", train_speed_mps=1.3)
    obs_blind, obs_seeing = blind.reset(), seeing.reset()
    previous = static_scans(synthetic_scene, obs_blind.robot_xy_m, blind_config)
    differs = 0
    while not blind.done:
        now = static_scans(synthetic_scene, obs_blind.robot_xy_m, blind_config)
        rows = obs_blind.active
        scans = obs_blind.state[:, :, :N_BINS]
        np.testing.assert_array_equal(scans[rows, 1], now[rows].astype(np.float32))
        np.testing.assert_array_equal(scans[rows, 0], previous[rows].astype(np.float32))
        np.testing.assert_array_equal(obs_blind.robot_xy_m, obs_seeing.robot_xy_m)
        differs += int(np.any(obs_seeing.state[rows, 1, :N_BINS] < scans[rows, 1]))
        # The privileged fields still show the people (baselines would see them).
        np.testing.assert_array_equal(obs_blind.people_present, obs_seeing.people_present)
        previous = np.where(rows[:, None], now, previous)
        obs_blind = blind.step(policy.act(obs_blind))
        obs_seeing = seeing.step(policy.act(obs_seeing))
    assert seeing.done
    assert differs > 0  # the seeing LiDAR did show people: the comparison has teeth
    blind_records, seeing_records = blind.records(), seeing.records()
    for b, s in zip(blind_records, seeing_records, strict=True):
        assert (b.contacts, b.close_contacts, b.end) == (s.contacts, s.close_contacts, s.end)
        np.testing.assert_array_equal(b.gaps_m, s.gaps_m)
    assert sum(r.contacts for r in blind_records) > 0  # contacts are counted while blind
