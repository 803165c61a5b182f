"""ONNX export: ONNX Runtime reproduces PyTorch for every network, recurrent state included."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
ort = pytest.importorskip("onnxruntime")
pytest.importorskip("onnx")

from deepmotion.cli.main import main  # noqa: E402
from deepmotion.models.checkpoint import save_checkpoint  # noqa: E402
from deepmotion.models.onnx_export import read_metadata  # noqa: E402
from deepmotion.models.registry import METHODS, build_model  # noqa: E402
from tests.models.tiny import TINY  # noqa: E402


def small_model(method: str, seed: int = 0):
    """A small network with random weights and random batch-norm statistics, in eval mode."""
    torch.manual_seed(seed)
    model = build_model(method, TINY[method])
    gen = torch.Generator().manual_seed(seed + 1)
    for module in model.modules():
        if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
            module.running_mean.copy_(torch.randn(module.running_mean.shape, generator=gen) * 0.3)
            module.running_var.copy_(torch.rand(module.running_var.shape, generator=gen) + 0.5)
    return model.eval()


def random_states(rng: np.random.Generator, batch: int) -> np.ndarray:
    """States (batch, 2, 721) like the simulator's: scans in metres, one-hot target, distance."""
    state = np.zeros((batch, 2, 721), np.float32)
    state[:, :, :360] = rng.uniform(0.0, 30.0, (batch, 2, 360))
    bins = rng.integers(0, 360, batch)
    state[np.arange(batch), :, 360 + bins] = 1.0
    state[:, :, 720] = rng.uniform(0.0, 20.0, (batch, 1))
    return state


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.slow
def test_onnx_runtime_matches_pytorch(method, tmp_path, capsys):
    assert set(TINY) == set(METHODS)
    model = small_model(method)
    ckpt = save_checkpoint(tmp_path / f"{method}.pt", model, TINY[method])
    out = tmp_path / "onnx" / f"{method}.onnx"
    assert main(["export", "--checkpoint", str(ckpt), "--onnx", str(out)]) == 0
    assert str(out) in capsys.readouterr().out
    meta = read_metadata(out)
    assert meta["method"] == method and meta["recurrent"] == model.recurrent
    session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    names = [i.name for i in session.get_inputs()]
    rng = np.random.default_rng(0)
    batch = 4
    if not model.recurrent:
        assert names == ["state"]
        for _ in range(3):
            state = random_states(rng, batch)
            logits, speed = session.run(None, {"state": state})
            with torch.no_grad():
                ref_logits, ref_speed, _ = model(torch.from_numpy(state))
            np.testing.assert_allclose(logits, ref_logits.numpy(), atol=1e-4, rtol=1e-4)
            np.testing.assert_allclose(speed, ref_speed.numpy(), atol=1e-4, rtol=1e-4)
        return
    assert names == ["state", "hidden"] and meta["hidden_shape"] == list(model.hidden_shape())
    hidden_onnx = np.zeros((batch, *model.hidden_shape()), np.float32)
    hidden_torch = model.initial_hidden(batch)
    changed = []
    for _ in range(10):  # the recurrent state is carried over 10 steps on both sides
        state = random_states(rng, batch)
        logits, speed, hidden_next = session.run(None, {"state": state, "hidden": hidden_onnx})
        with torch.no_grad():
            ref_logits, ref_speed, hidden_torch = model(torch.from_numpy(state), hidden_torch)
        np.testing.assert_allclose(logits, ref_logits.numpy(), atol=1e-4, rtol=1e-4)
        np.testing.assert_allclose(speed, ref_speed.numpy(), atol=1e-4, rtol=1e-4)
        np.testing.assert_allclose(hidden_next, hidden_torch.numpy(), atol=1e-4, rtol=1e-4)
        changed.append(np.abs(hidden_next - hidden_onnx).max())
        hidden_onnx = hidden_next
    assert min(changed) > 1e-4  # the state really evolves, so carrying it is tested


def test_export_errors(tmp_path, capsys):
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    assert (
        main(
            [
                "export",
                "--checkpoint",
                str(tmp_path / "junk.pt"),
                "--onnx",
                str(tmp_path / "x.onnx"),
            ]
        )
        == 1
    )
    assert "junk.pt" in capsys.readouterr().err
    ckpt = save_checkpoint(tmp_path / "g.pt", small_model("grp"), TINY["grp"])
    assert main(["export", "--checkpoint", str(ckpt), "--onnx", str(tmp_path / "x.txt")]) == 1
    assert ".onnx" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.pt", "junk.pt"]


@pytest.mark.slow
def test_a_plus_network_with_pace_features_exports(tmp_path, capsys):
    import dataclasses

    config = dataclasses.replace(TINY["deepmotion_plus"], pace_features=True)
    torch.manual_seed(0)
    model = build_model("deepmotion_plus", config).eval()
    ckpt = save_checkpoint(tmp_path / "plus.pt", model, config)
    out = tmp_path / "plus.onnx"
    assert main(["export", "--checkpoint", str(ckpt), "--onnx", str(out)]) == 0
    session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(1)
    hidden = np.zeros((3, *model.hidden_shape()), np.float32)
    hidden_torch = model.initial_hidden(3)
    for _ in range(3):
        state = random_states(rng, 3)
        logits, speed, hidden = session.run(None, {"state": state, "hidden": hidden})
        with torch.no_grad():
            ref_logits, ref_speed, hidden_torch = model(torch.from_numpy(state), hidden_torch)
        np.testing.assert_allclose(logits, ref_logits.numpy(), atol=1e-4, rtol=1e-4)
        np.testing.assert_allclose(speed, ref_speed.numpy(), atol=1e-4, rtol=1e-4)
