"""deepmotion_plus's training states: ray-cast where the robot is, labelled from the recording;
and its trainer: deterministic, writes its files, selects a round."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from deepmotion import DeepMotionWarning, load_scene, simulate_scan
from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.models.checkpoint import load_checkpoint
from deepmotion.models.plus import PlusConfig, PlusNet, min_pool
from deepmotion.training.plus_data import (
    KIND_PERTURBED,
    KIND_RECORDED,
    LabelConfig,
    PlusSamples,
    clearance_labels,
    goal_frame,
    mirrored,
    perceived,
    perception_labels,
    perturbed_samples,
    recorded_samples,
)
from deepmotion.training.plus_train import PlusTrainConfig, train_plus
from tests.helpers import metric_homography, write_scene
from tests.models.tiny import TINY


def test_perturbed_states_are_ray_cast_from_the_perturbed_pose(synthetic_scene: Scene) -> None:
    config = LabelConfig()
    people = synthetic_scene.usable_people[:4]
    recorded = recorded_samples(synthetic_scene, people, config)
    perturbed = perturbed_samples(synthetic_scene, people, 1, np.random.default_rng(0), config)
    assert np.all(recorded.kind == KIND_RECORDED) and np.all(perturbed.kind == KIND_PERTURBED)
    offsets = []
    for i in range(0, len(perturbed), max(len(perturbed) // 6, 1)):
        pid, frame, xy = perturbed.person_id[i], perturbed.frame[i], perturbed.xy_m[i]
        track = synthetic_scene.track(int(pid))
        t = int(np.nonzero(track.frames == frame)[0][0])
        offsets.append(np.linalg.norm(xy - track.xy_m[t]))
        scan = simulate_scan(synthetic_scene, int(frame), xy, exclude=int(pid))
        expected = goal_frame(scan[None, None].astype(np.float32), perturbed.goal_bin[i : i + 1])
        np.testing.assert_allclose(perturbed.scans_m[i, 0], expected[0, 0], atol=1e-4)
        on_path = simulate_scan(synthetic_scene, int(frame), track.xy_m[t], exclude=int(pid))
        assert not np.allclose(scan, on_path, atol=1e-3)  # not copied from the recorded pose
    assert 0.0 < max(offsets) <= config.radius_m + 1e-9


def _two_people(tmp_path: Path) -> Scene:
    """An empty 20 m square; person 1 stands at (5, 5) for 10 frames, person 2 walks from
    (8, 5) towards it at 1 m/s (0.4 m per 0.4 s frame)."""
    rows = [(10 * k, 1, 5.0, 5.0 + 0.001 * k) for k in range(10)]
    rows += [(10 * k, 2, 8.0 - 0.4 * k, 5.0) for k in range(10)]
    occ = np.zeros((400, 400), bool)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeepMotionWarning)
        return load_scene(write_scene(tmp_path / "two", occ, metric_homography(0.05, 400), rows))


def test_perception_labels_name_the_person_and_their_next_velocity(tmp_path: Path) -> None:
    scene = _two_people(tmp_path)
    config = LabelConfig()
    xy, frames, owner = np.array([[5.0, 5.0]]), np.array([0]), np.array([1])
    scan = simulate_scan(scene, 0, xy[0], exclude=1).astype(np.float32)
    goal_bin = np.array([0])  # goal frame = world frame
    person, velocity = perception_labels(scene, xy, frames, owner, scan[None], goal_bin, config)
    # Person 2 is 3 m away along +x: pooled beams 0 and 89 (beams 356..3) see it.
    assert person.shape == (1, 90) and person[0, 0] and person[0, 89]
    assert person.sum() <= 4  # a 0.4 m disc at 3 m covers about 8 degrees
    # Walking towards the robot at 1 m/s: along the beam -1, across 0.
    np.testing.assert_allclose(velocity[0, 0], [-1.0, 0.0], atol=0.05)
    assert np.all(velocity[0, ~person[0]] == 0.0)


def test_the_network_clearance_from_true_perception_matches_the_recorded_future(
    tmp_path: Path,
) -> None:
    """Fed the true perception labels, the network's analytic clearance is the recording's
    (for people walking at constant velocity) or a little more cautious: every beam on the
    person stands for a whole person, so the person looks a little wider than it is."""
    scene = _two_people(tmp_path)
    model = PlusConfig()
    config = LabelConfig(
        beam_pool=model.beam_pool,
        collision_bins=model.n_beams,
        speed_levels_mps=model.speed_levels_mps,
        horizon_steps=model.horizon_steps,
        max_clearance_m=model.max_clearance_m,
    )
    xy, frames, owner = np.array([[5.0, 5.0]]), np.array([0]), np.array([1])
    scan = simulate_scan(scene, 0, xy[0], exclude=1).astype(np.float32)
    goal_bin = np.array([0])
    person, velocity = perception_labels(scene, xy, frames, owner, scan[None], goal_bin, config)
    net = PlusNet(model)
    pooled = min_pool(torch.from_numpy(scan[None]), model.beam_pool)
    ours = net.clearance(
        torch.from_numpy(person.astype(np.float32)), torch.from_numpy(velocity), pooled
    ).numpy()[0]
    recorded = clearance_labels(scene, xy, frames, owner, goal_bin, config)[0].astype(np.float32)
    # Towards the person the clearance is short, away from it clear; the two agree.
    assert recorded[0, 2] < 0.3 and recorded[45, 2] == config.max_clearance_m
    assert np.all(ours <= recorded + 0.01)
    assert np.abs(ours - recorded).mean() < 0.02 and np.abs(ours - recorded).max() < 0.15


def test_the_perceived_helper_reports_hits_and_misses() -> None:
    truth = np.array([[True, False, True, False]])
    predicted = np.array([[0.9, 0.8, 0.2, 0.1]])
    stats = perceived(predicted, truth)
    assert stats == {"recall": 0.5, "precision": 0.5}


def _tiny_plus_run(
    scene: Scene, out: Path, seed: int = 3, rounds: tuple[int, ...] = (2, 1)
) -> dict:
    config = PlusTrainConfig(
        seed=seed,
        round_epochs=rounds,
        batch_size=64,
        max_people=12,
        rollout_steps_per_episode=10,
        rollout_max_steps=40,
        validation_max_steps=60,
    )
    train_plus(config, [scene], out, model_config=TINY["deepmotion_plus"], progress=False)
    return json.loads((out / "metrics.json").read_text())


@pytest.mark.slow
def test_training_is_seeded_writes_its_files_and_selects_a_round(
    synthetic_scene: Scene, tmp_path: Path
) -> None:
    a = _tiny_plus_run(synthetic_scene, tmp_path / "a")
    b = _tiny_plus_run(synthetic_scene, tmp_path / "b")
    for name in ("best.pt", "split.json", "metrics.json", "training_curve.png"):
        assert (tmp_path / "a" / name).is_file(), name
    assert len(a["rounds"]) == 2
    assert a["rounds"][1]["samples_by_kind"][2] > 0  # the second round added rollout states
    strip = lambda m: [{k: v for k, v in r.items() if k != "time_s"} for r in m["rounds"]]  # noqa: E731
    assert strip(a) == strip(b)
    wa, wb = (load_checkpoint(tmp_path / x / "best.pt")[0].state_dict() for x in "ab")
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    best = a["rounds"][a["best_round"]]
    assert best["val_score"] == min(r["val_score"] for r in a["rounds"])
    model, meta = load_checkpoint(tmp_path / "a" / "best.pt")
    assert meta.method == "deepmotion_plus" and isinstance(model, PlusNet)
    c = _tiny_plus_run(synthetic_scene, tmp_path / "c", seed=4, rounds=(2,))
    assert c["rounds"][0]["train_loss"] != a["rounds"][0]["train_loss"]


def test_a_run_folder_is_never_overwritten(synthetic_scene: Scene, tmp_path: Path) -> None:
    from deepmotion.errors import DeepMotionError

    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "best.pt").write_bytes(b"the user's own file")
    with pytest.raises(DeepMotionError, match="already"):
        _tiny_plus_run(synthetic_scene, tmp_path / "a")
    assert (tmp_path / "a" / "best.pt").read_bytes() == b"the user's own file"


def test_a_person_beyond_the_view_range_is_not_labelled_a_person(tmp_path: Path) -> None:
    """The network cannot see past its view range, so no beam there is labelled a person
    (person 2 stands 3 m away: a person with a 5 m view, not with a 2 m one)."""
    scene = _two_people(tmp_path)
    xy, frames, owner = np.array([[5.0, 5.0]]), np.array([0]), np.array([1])
    scan = simulate_scan(scene, 0, xy[0], exclude=1).astype(np.float32)[None]
    goal_bin = np.array([0])
    seen = {}
    for view in (None, 5.0, 2.0):
        config = LabelConfig(view_range_m=view)
        seen[view], velocity = perception_labels(scene, xy, frames, owner, scan, goal_bin, config)
        assert np.all(velocity[0, ~seen[view][0]] == 0.0)
    assert seen[None][0, 0] and np.array_equal(seen[None], seen[5.0])
    assert not seen[2.0].any()


def test_the_trainer_labels_with_the_network_view_range() -> None:
    labels = PlusTrainConfig().label_config(PlusConfig(view_range_m=4.0))
    assert labels.view_range_m == 4.0 and labels.seen_range_m == 4.0
    assert PlusTrainConfig().label_config(PlusConfig(view_range_m=None)).seen_range_m == 30.0


def _mirror_scene(tmp_path: Path, name: str, angles_deg: list[float], turn: float) -> Scene:
    """No walls; the robot's person (1) stands at (10, 10); each other person starts 3 m
    away at one of ``angles_deg`` and walks 0.4 m per frame at ``angle + turn`` degrees."""
    rows = [(10 * k, 1, 10.0, 10.0 + 0.001 * k) for k in range(4)]
    for pid, angle in enumerate(angles_deg, start=2):
        a, h = np.radians(angle), np.radians(angle + turn)
        for k in range(4):
            x = 10.0 + 3.0 * np.cos(a) + 0.4 * k * np.cos(h)
            y = 10.0 + 3.0 * np.sin(a) + 0.4 * k * np.sin(h)
            rows.append((10 * k, pid, float(x), float(y)))
    occ = np.zeros((400, 400), bool)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeepMotionWarning)
        return load_scene(
            write_scene(tmp_path / name, occ, metric_homography(0.05, 400), sorted(rows))
        )


def _state_of(scene: Scene, direction_bin: int, robot_velocity: list[float]) -> PlusSamples:
    """The robot's state at frame 0 in ``scene`` (goal bin 0: goal frame = world frame)."""
    config = LabelConfig()
    xy, frames, owner, goal_bin = (
        np.array([[10.0, 10.0]]),
        np.array([0]),
        np.array([1]),
        np.array([0]),
    )
    scan = simulate_scan(scene, 0, xy[0], exclude=1).astype(np.float32)[None]
    person, velocity = perception_labels(scene, xy, frames, owner, scan, goal_bin, config)
    one = np.ones(1, np.float32)
    return PlusSamples(
        scans_m=np.repeat(scan[:, None], 2, axis=1),
        velocities_mps=np.array([[robot_velocity]], np.float32),
        goal_distance_m=7.0 * one,
        direction_bin=np.array([direction_bin]),
        speed_mps=one,
        person=person,
        person_velocity_mps=velocity,
        nearest_gap_m=one,
        kind=np.zeros(1, np.int8),
        xy_m=xy,
        goal_bin=goal_bin,
        frame=frames,
        person_id=owner,
        scene=np.array([scene.name]),
    )


def test_a_mirrored_state_is_the_state_of_the_mirrored_scene(tmp_path: Path) -> None:
    """Reflecting the people across the centre of pooled beam 0 (1.5 degrees) and ray-casting
    gives the mirrored scans, person labels and velocities; heading bins and the robot's
    velocity reflect across the same line; mirroring twice changes nothing."""
    angles, turn = [20.0, 75.0, 200.0], 150.0
    a = _mirror_scene(tmp_path, "a", angles, turn)
    b = _mirror_scene(tmp_path, "b", [3.0 - x for x in angles], -turn)
    state = _state_of(a, direction_bin=10, robot_velocity=[1.0, 0.5])
    seen, expected = mirrored(state, 4), _state_of(b, direction_bin=0, robot_velocity=[0.0, 0.0])
    assert state.person.sum() >= 3 and (state.scans_m < 30).sum() > 10
    np.testing.assert_allclose(seen.scans_m, expected.scans_m, atol=1e-3)
    assert np.array_equal(seen.person, expected.person)
    np.testing.assert_allclose(seen.person_velocity_mps, expected.person_velocity_mps, atol=1e-3)
    # heading bin 10 covers [10, 11) degrees; reflected across 1.5: (-9, -8], bin 352
    assert int(seen.direction_bin[0]) == 352
    r = np.radians(3.0)
    reflected = [np.cos(r) * 1.0 + np.sin(r) * 0.5, np.sin(r) * 1.0 - np.cos(r) * 0.5]
    np.testing.assert_allclose(seen.velocities_mps[0, 0], reflected, atol=1e-6)
    twice = mirrored(seen, 4)
    for field in ("scans_m", "direction_bin", "person", "person_velocity_mps"):
        assert np.array_equal(getattr(twice, field), getattr(state, field))
    np.testing.assert_allclose(twice.velocities_mps, state.velocities_mps, atol=1e-6)


def test_mirrored_batches_are_seeded_and_off_by_default(synthetic_scene: Scene) -> None:
    """``mirror_fraction`` mirrors that share of each batch (a pick from the epoch's
    generator); at 0 (the default) nothing is drawn, so runs keep their random stream."""
    from deepmotion.training.plus_train import _batch

    samples = recorded_samples(synthetic_scene, synthetic_scene.usable_people[:6], LabelConfig())
    rows = np.arange(min(64, len(samples)))
    off = PlusTrainConfig()
    assert off.mirror_fraction == 0.0
    rng = np.random.default_rng(5)
    before = rng.bit_generator.state
    plain = _batch(samples, rows, off, 4, rng)
    assert rng.bit_generator.state == before
    assert np.array_equal(plain.scans_m, samples.scans_m[rows])
    half = dataclasses.replace(off, mirror_fraction=0.5)
    a = _batch(samples, rows, half, 4, np.random.default_rng(5))
    b = _batch(samples, rows, half, 4, np.random.default_rng(5))
    assert np.array_equal(a.scans_m, b.scans_m) and np.array_equal(a.direction_bin, b.direction_bin)
    flipped = np.random.default_rng(5).random(len(rows)) < 0.5
    assert 0 < flipped.sum() < len(rows)
    seen = mirrored(samples.take(rows[flipped]), 4)
    assert np.array_equal(a.scans_m[flipped], seen.scans_m)
    assert np.array_equal(a.scans_m[~flipped], samples.scans_m[rows[~flipped]])
    with pytest.raises(DeepMotionError, match="mirror_fraction"):
        PlusTrainConfig(mirror_fraction=1.5)
