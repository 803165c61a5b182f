"""A checkpoint's claimed sizes are checked before its model is built: a tiny file claiming a
huge network is refused with one clear error, in little memory (measured in a subprocess)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from deepmotion.errors import DeepMotionError
from deepmotion.models.checkpoint import load_checkpoint, save_checkpoint
from deepmotion.models.registry import build_model
from tests.models.tiny import TINY

ROOT = Path(__file__).resolve().parents[2]


def _forged(tmp_path: Path, method: str, name: str, **claims: object) -> Path:
    """A checkpoint of ``method``'s tiny network whose model_config claims ``claims``."""
    path = save_checkpoint(tmp_path / "real.pt", build_model(method, TINY[method]), TINY[method])
    payload = torch.load(path, weights_only=True)
    payload["model_config"].update(claims)
    torch.save(payload, tmp_path / name)
    return tmp_path / name


PEAK = """
import json, resource, sys
from deepmotion.errors import DeepMotionError
from deepmotion.models.checkpoint import load_checkpoint
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
try:
    load_checkpoint(sys.argv[1])
    message = None
except DeepMotionError as err:
    message = str(err)
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"message": message, "grew_kib": after - before}))
"""


@pytest.mark.slow
def test_a_tiny_checkpoint_claiming_a_huge_lstm_is_refused_before_it_is_built(
    tmp_path: Path,
) -> None:
    path = _forged(tmp_path, "deepmotion_lstm", "huge.pt", lstm_size=12000)
    assert path.stat().st_size < 1_000_000
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", PEAK, str(path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    message = result["message"]
    assert message is not None and str(path) in message and "\n" not in message
    assert "lstm_size" in message and "12000" in message, message
    assert result["grew_kib"] < 100 * 1024, result  # under 100 MB more than torch's own


@pytest.mark.parametrize(
    ("method", "claims", "words"),
    [
        ("deepmotion_lstm", {"lstm_size": 12000}, "lstm_size"),
        ("deepmotion_lstm", {"n_conv_layers": 10**9}, "n_conv_layers"),
        ("emp", {"fc_sizes": [4096] * 5}, "parameters"),
        ("emp", {"fc_sizes": [16] * 10**4}, "fc_sizes"),
        ("deepmotion_plus", {"horizon_steps": 10**9}, "horizon_steps"),
        ("deepmotion_plus", {"trunk_channels": 3000, "kernel_size": 999}, "parameters"),
        ("grp", {"fc_size": 16}, "shape"),
    ],
)
def test_claimed_sizes_are_checked_against_bounds_and_the_stored_shapes(
    tmp_path: Path, method: str, claims: dict, words: str
) -> None:
    path = _forged(tmp_path, method, "forged.pt", **claims)
    with pytest.raises(DeepMotionError) as err:
        load_checkpoint(path)
    assert err.value.file == str(path) and "\n" not in str(err.value)
    assert words in str(err.value), str(err.value)


def test_a_stored_tensor_of_another_shape_is_named(tmp_path: Path) -> None:
    path = save_checkpoint(tmp_path / "m.pt", build_model("emp", TINY["emp"]), TINY["emp"])
    payload = torch.load(path, weights_only=True)
    name = next(iter(payload["state_dict"]))
    payload["state_dict"][name] = torch.zeros(3, 3)
    torch.save(payload, tmp_path / "reshaped.pt")
    with pytest.raises(DeepMotionError, match=name) as err:
        load_checkpoint(tmp_path / "reshaped.pt")
    assert "(3, 3)" in str(err.value)
