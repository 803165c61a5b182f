from __future__ import annotations

import numpy as np
import pytest

from deepmotion import simulate_scan
from deepmotion.simulator.encoding import direction_bin
from deepmotion.simulator.samples import build_samples, concatenate


def test_samples_label_every_step_with_the_recorded_velocity(synthetic_scene) -> None:
    pids = synthetic_scene.people[:5]
    samples = build_samples(synthetic_scene, pids)
    lengths = [len(synthetic_scene.track(p)) - 1 for p in pids]
    assert len(samples) == sum(lengths)
    np.testing.assert_array_equal(samples.track_lengths(), lengths)
    track = synthetic_scene.track(pids[0])
    velocity = np.diff(track.xy_m, axis=0) / synthetic_scene.dt_s
    np.testing.assert_allclose(
        samples.speed_mps[: lengths[0]], np.linalg.norm(velocity, axis=1), rtol=1e-6
    )
    np.testing.assert_array_equal(samples.direction_bin[: lengths[0]], direction_bin(velocity))
    # scan at step 1 is simulated at the recorded position and frame, without the person
    scan = simulate_scan(synthetic_scene, track.frames[1], track.xy_m[1], exclude=track.person_id)
    np.testing.assert_allclose(samples.scan_m[1], scan, rtol=1e-6)
    np.testing.assert_array_equal(samples.scan_prev_m[1], samples.scan_m[0])
    np.testing.assert_array_equal(samples.scan_prev_m[0], samples.scan_m[0])  # z_0 twice
    assert samples.states().shape == (len(samples), 2, 721)


@pytest.mark.parametrize("k", [1, 90, 359])
def test_rotation_augmentation_rolls_every_array(synthetic_scene, k: int) -> None:
    samples = build_samples(synthetic_scene, synthetic_scene.people[:3])
    turned = samples.rotated(k)
    np.testing.assert_array_equal(turned.scan_m, np.roll(samples.scan_m, k, axis=1))
    np.testing.assert_array_equal(turned.scan_prev_m, np.roll(samples.scan_prev_m, k, axis=1))
    np.testing.assert_array_equal(
        turned.target[:, :360], np.roll(samples.target[:, :360], k, axis=1)
    )
    np.testing.assert_array_equal(turned.target[:, 360], samples.target[:, 360])
    np.testing.assert_array_equal(turned.direction_bin, (samples.direction_bin + k) % 360)
    np.testing.assert_array_equal(turned.speed_mps, samples.speed_mps)


def test_per_row_rotation_and_track_selection(synthetic_scene) -> None:
    samples = build_samples(synthetic_scene, synthetic_scene.people[:4])
    shifts = np.arange(len(samples)) % 360
    turned = samples.rotated(shifts)
    for row in (0, 7, len(samples) - 1):
        np.testing.assert_array_equal(turned.scan_m[row], np.roll(samples.scan_m[row], shifts[row]))
    picked = samples.select_tracks(np.array([2, 0]))
    assert picked.person_id.tolist() == [samples.person_id[2], samples.person_id[0]]
    joined = concatenate(
        [samples.select_tracks(np.array([0])), samples.select_tracks(np.array([1, 2, 3]))]
    )
    np.testing.assert_array_equal(joined.scan_m, samples.scan_m)
    np.testing.assert_array_equal(joined.offsets, samples.offsets)
