"""``known_map`` at training: every training state of ``deepmotion_plus`` (recorded, perturbed,
rollout) is cast with the static map's returns taken out, as the network reads its scans in
closed loop with the setting on; off, the states are as before; a scene without a map is the
same either way."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from deepmotion.models.plus import PlusNet
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.encoding import N_BINS
from deepmotion.simulator.lidar import LidarConfig, cast_static, scene_walls
from deepmotion.training.plus_data import (
    KIND_ROLLOUT,
    LabelConfig,
    perturbed_samples,
    recorded_samples,
    rollout_samples,
)
from deepmotion.training.plus_train import closed_loop
from tests.models.tiny import TINY
from tests.simulator.test_route import _scene, walled_scene

LABELS = LabelConfig(history=3)
KNOWN = dataclasses.replace(LABELS, known_map=True)


def _world_scans(samples) -> np.ndarray:
    """The samples' current scans back in the world frame (beam k at k degrees)."""
    index = np.mod(np.arange(N_BINS)[None, :] - samples.goal_bin[:, None], N_BINS)
    return np.take_along_axis(samples.scans_m[:, 0], index, axis=1)


def _map_scans(scene, samples) -> np.ndarray:
    return cast_static(scene_walls(scene), samples.xy_m.astype(np.float64), LidarConfig())


def test_recorded_and_perturbed_states_lose_the_walls_returns_only(tmp_path: Path) -> None:
    scene = walled_scene(tmp_path)
    rng = np.random.default_rng
    for make in (
        lambda cfg: recorded_samples(scene, [1, 2], cfg),
        lambda cfg: perturbed_samples(scene, [1, 2], 1, rng(0), cfg),
    ):
        full, known = make(LABELS), make(KNOWN)
        np.testing.assert_array_equal(full.xy_m, known.xy_m)  # the same states
        changed = known.scans_m != full.scans_m
        assert changed.sum() > 100  # the wall is in view of many states
        np.testing.assert_array_equal(known.scans_m[changed], LABELS.lidar_range_m)
        # what was taken out was the wall's: within 5 cm of the map alone, from the same place
        world_full, world_known = _world_scans(full), _world_scans(known)
        walls = _map_scans(scene, full)
        out = world_known != world_full
        assert np.all(np.abs(world_full[out] - walls[out]) <= 0.05 + 1e-5)
        # no return the network is given lies on the wall
        kept = world_known < LABELS.lidar_range_m
        assert not np.any(np.abs(world_known[kept] - walls[kept]) <= 0.05 - 1e-5)


def test_a_scene_without_a_map_gives_the_same_states(tmp_path: Path) -> None:
    scene = _scene(tmp_path, "open", None)
    full, known = recorded_samples(scene, [1, 2], LABELS), recorded_samples(scene, [1, 2], KNOWN)
    np.testing.assert_array_equal(full.scans_m, known.scans_m)
    np.testing.assert_array_equal(full.person, known.person)


def test_rollouts_record_the_scans_the_network_read(tmp_path: Path) -> None:
    scene = walled_scene(tmp_path)
    sim = SimConfig(max_steps=30)
    for known_map, labels in ((False, LABELS), (True, KNOWN)):
        model = PlusNet(dataclasses.replace(TINY["deepmotion_plus"], known_map=known_map))
        records, recorder = closed_loop(model, scene, [1], sim, recorder=True)
        assert len(records) == 1 and len(recorder.steps) > 5
        samples = rollout_samples(
            scene, [1], recorder, labels, max_steps_per_episode=30, rng=np.random.default_rng(0)
        )
        assert np.all(samples.kind == KIND_ROLLOUT)
        world, walls = _world_scans(samples), _map_scans(scene, samples)
        on_wall = (np.abs(world - walls) <= 0.04) & (world < labels.lidar_range_m)
        if known_map:
            assert not on_wall.any()  # the wall was never in what the network read
        else:
            assert on_wall.sum() > 50  # the wall is in view: without the setting it is read
