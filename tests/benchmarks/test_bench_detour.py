"""``deepmotion bench detour``: it times the detour on states of the recorded people (one at a
time), says which share a wall blocked, and with a checkpoint times the whole policy step with
and without the detour (speed is measured, never asserted)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from deepmotion.benchmarks.detour import recorded_states
from deepmotion.cli.main import main
from deepmotion.models.checkpoint import save_checkpoint
from deepmotion.simulator.encoding import N_BINS
from tests.export.test_onnx import small_model
from tests.models.tiny import TINY


@pytest.mark.slow
def test_the_states_are_people_at_recorded_positions_heading_for_their_last(synthetic_scene):
    states = recorded_states(synthetic_scene, 50, range_m=30.0, seed=0)
    assert states.shape == (50, 2, 2 * N_BINS + 1)
    np.testing.assert_array_equal(states[:, 0], states[:, 1])  # the scan twice, as at t = 0
    assert np.all(states[:, 1, :N_BINS] <= 30.0) and np.all(states[:, 1, :N_BINS] > 0.0)
    np.testing.assert_array_equal(states[:, 1, N_BINS : 2 * N_BINS].sum(axis=1), 1.0)
    again = recorded_states(synthetic_scene, 50, range_m=30.0, seed=0)
    np.testing.assert_array_equal(states, again)  # seeded


@pytest.mark.slow
def test_bench_detour_command(synthetic_dir: Path, tmp_path: Path, capsys) -> None:
    ckpt = save_checkpoint(
        tmp_path / "plus.pt", small_model("deepmotion_plus"), TINY["deepmotion_plus"]
    )
    out = tmp_path / "bench.json"
    argv = ["bench", "detour", "--data", str(synthetic_dir), "--states", "40"]
    assert main([*argv, "--checkpoint", str(ckpt), "--out", str(out)]) == 0
    (result,) = json.loads(out.read_text())["detour"]
    assert result["benchmark"] == "detour" and result["states"] == 40
    assert 0.0 <= result["blocked_share"] <= 1.0 and result["median_s"] > 0
    assert result["policy_step_s"] > 0 and result["network_step_s"] > 0
    assert "ms per robot-step" in capsys.readouterr().out
    assert main([*argv, "--states", "0"]) == 1  # one clear error
