"""OnnxPolicy drives the simulator like the PyTorch policy of the same checkpoint."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("onnxruntime")

from deepmotion.cli.main import main
from deepmotion.evaluation.runner import run_episodes
from deepmotion.models.checkpoint import load_policy, save_checkpoint
from deepmotion.models.onnx_policy import OnnxPolicy
from deepmotion.simulator import SimConfig
from tests.export.test_onnx import small_model
from tests.models.tiny import TINY


@pytest.mark.parametrize("method", ["deepmotion_lstm", "grp"])
@pytest.mark.slow
def test_onnx_policy_matches_the_torch_policy_in_closed_loop(method, synthetic_scene, tmp_path):
    ckpt = save_checkpoint(tmp_path / f"{method}.pt", small_model(method), TINY[method])
    onnx_path = tmp_path / f"{method}.onnx"
    assert main(["export", "--checkpoint", str(ckpt), "--onnx", str(onnx_path)]) == 0
    people = synthetic_scene.people[:6]
    sim = SimConfig(max_steps=15)
    ours = run_episodes(OnnxPolicy(onnx_path), synthetic_scene, people, sim)
    reference = run_episodes(load_policy(ckpt), synthetic_scene, people, sim)
    for a, b in zip(ours, reference, strict=True):
        assert a.end == b.end and a.steps == b.steps and a.contacts == b.contacts
        np.testing.assert_allclose(a.path_xy_m, b.path_xy_m, atol=1e-5)


@pytest.mark.slow
def test_evaluate_an_onnx_file(synthetic_dir, tmp_path, capsys):
    ckpt = save_checkpoint(tmp_path / "g.pt", small_model("grp"), TINY["grp"])
    onnx_path = tmp_path / "g.onnx"
    assert main(["export", "--checkpoint", str(ckpt), "--onnx", str(onnx_path)]) == 0
    out = tmp_path / "eval"
    args = ["evaluate", "--onnx", str(onnx_path), "--data", str(synthetic_dir), "--out", str(out)]
    assert main([*args, "--max-steps", "10", "--no-figures"]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["methods"]["grp@onnx"]["n"] > 0
    assert results["config"]["onnx"] == str(onnx_path)


def test_a_file_that_is_not_an_export_is_refused(tmp_path):
    from deepmotion import DeepMotionError

    bad = tmp_path / "x.onnx"
    bad.write_bytes(b"not onnx")
    with pytest.raises(DeepMotionError, match=r"x\.onnx"):
        OnnxPolicy(bad)
