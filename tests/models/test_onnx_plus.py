"""The exported graph's clearance (deepmotion.models.onnx_plus): the clearance of PlusNet's own
code, in fewer passes; the graph exported with it decides as the graph exported without it,
and the PyTorch path is left as it was."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from deepmotion.models.onnx_plus import export_twin, graph_clearance
from deepmotion.models.plus import PlusNet
from tests.models.plus_inputs import random_plus_net


def _perception(n: int, seed: int, person: float | None) -> tuple[torch.Tensor, ...]:
    """Person probabilities (``person``: all that, else random), velocities and pooled ranges
    (some beyond the view) of ``n`` states."""
    g = torch.Generator().manual_seed(seed)
    prob = torch.rand(n, 90, generator=g) if person is None else torch.full((n, 90), person)
    velocity = torch.randn(n, 90, 2, generator=g)
    pooled = torch.rand(n, 90, generator=g) * 7.0  # 0-7 m: some beyond the 6 m view
    return prob, velocity, pooled


@pytest.mark.parametrize("person", [None, 0.0, 1.0])  # mixed, nobody, every beam a person
@pytest.mark.parametrize("n", [1, 3])
def test_the_graph_clearance_is_the_networks_clearance(person, n) -> None:
    net = random_plus_net(seed=11)
    inputs = _perception(n, seed=n, person=person)
    with torch.no_grad():
        want = net.clearance(*inputs)
        got = graph_clearance(net, *inputs)
    assert want.shape == (n, 90, 5) and 0.0 < float(want.mean()) < 1.5  # not all clipped
    # the same squared distances up to the rounding of their sum (metres, not squared)
    torch.testing.assert_close(got, want, rtol=0, atol=1e-5)


def test_the_twin_shares_the_layers_and_leaves_the_network_as_it_was() -> None:
    net = random_plus_net(seed=12)
    twin = export_twin(net)
    assert twin is not net and twin.trunk is net.trunk and twin.beam_units is net.beam_units
    assert "clearance" in vars(twin) and "clearance" not in vars(net)
    assert net.clearance.__func__ is PlusNet.clearance
    other = torch.nn.Linear(2, 2)
    assert export_twin(other) is other  # the paper's networks are exported as they are


def test_the_graph_with_it_decides_as_the_graph_without_it(monkeypatch) -> None:
    pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    from deepmotion.models import onnx_export
    from deepmotion.models.onnx_runtime import single_thread_session
    from tests.models.plus_inputs import random_plus_states

    net = random_plus_net(seed=13)
    fewer = single_thread_session(onnx_export.onnx_bytes(net, method="deepmotion_plus", batch=1))
    monkeypatch.setattr(onnx_export, "export_twin", lambda model: model)
    plain = single_thread_session(onnx_export.onnx_bytes(net, method="deepmotion_plus", batch=1))
    hidden = net.initial_hidden(1).numpy()
    for state in random_plus_states(30, seed=9):
        feeds = {"state": state[None], "hidden": hidden}
        want, got = plain.run(None, feeds), fewer.run(None, feeds)
        assert want[0].argmax() == got[0].argmax()
        for w, g in zip(want, got, strict=True):
            np.testing.assert_allclose(g, w, rtol=1e-6, atol=1e-6)
        hidden = want[2]
