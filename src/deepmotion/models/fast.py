"""Inference-only fast paths: the same outputs as the training modules, computed cheaper.

Where the time of one DeepMoTIon step goes in plain PyTorch (batch 1, one thread; see
``docs/models.md`` and ``deepmotion bench networks``): oneDNN's convolution has ~70 us of fixed
cost per call, nine times; ``nn.LSTM`` ~200 us per call at batch 1; batch norm over the 11.9k
features ~45 us; the bottleneck projection ~300 us (memory-bound on 6 MB of weights). The fast
path:

* runs the convolutions with PyTorch's native kernel for small batches
  (:func:`small_batch_context`), and computes the skip-from-input term of all layers in one
  convolution of the raw input;
* folds the (eval-mode) batch norm into the bottleneck projection (or, without a bottleneck,
  into the LSTM input weights), and both LSTMs' input projections into one matrix product;
* runs the LSTM cell as plain matrix products.

:func:`fast_inference` snapshots the weights: build it again after changing them.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from deepmotion.models.base import SCAN_WIDTH, InferenceWrapper, StateNetwork
from deepmotion.models.deepmotion_net import DeepMotionNet
from deepmotion.models.fast_plus import FastPlus
from deepmotion.models.plus import PlusNet
from deepmotion.simulator.encoding import STATE_WIDTH, TARGET_SIZE

SMALL_BATCH = 8  # up to this many states, the native convolution beats oneDNN's


@contextlib.contextmanager
def flush_denormals() -> Iterator[None]:
    """Treat subnormal floats (below 1.2e-38) as zero on this thread's CPU while inside.

    Adam with weight decay drives the weights of units that get no gradient towards zero, and
    ``deepmotion_plus``'s trained weights hold thousands of subnormal values; every arithmetic
    operation on one is many times slower on x86 CPUs (its forward and backward pass 3x
    slower). A product with a subnormal is itself below 1.2e-38 and vanishes in any sum with a
    normal number, so the outputs are unchanged in practice (tested: the same 250 ETH
    episodes, path for path). The switch is per thread (torch's intra-op threads keep theirs)
    and torch has no getter for it: whether it was on is read from a subnormal product (a
    numpy one: the switch is the CPU's, numpy's arithmetic obeys it too, and a numpy scalar
    costs less than a tensor), and restored on the way out (so the contexts nest).
    """
    was_on = bool(np.float32(np.finfo(np.float32).tiny / 4) * np.float32(1.0) == 0.0)
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(was_on)


@contextlib.contextmanager
def small_batch_context(batch: int) -> Iterator[None]:
    """Disable oneDNN convolutions for ``batch <= SMALL_BATCH`` states (faster there).

    Flips the same switch as ``torch.backends.mkldnn.flags(enabled=False)``, without the
    warning that one prints on every call.
    """
    if batch > SMALL_BATCH:
        yield
        return
    previous = torch._C._get_mkldnn_enabled()
    torch._C._set_mkldnn_enabled(False)
    try:
        yield
    finally:
        torch._C._set_mkldnn_enabled(previous)


class FastDeepMotion(InferenceWrapper):
    """Single-step inference of a :class:`DeepMotionNet` in eval mode; sequences fall back."""

    def __init__(self, model: DeepMotionNet):
        super().__init__()
        model = model.eval()
        self.model = model
        cfg = model.config
        self.recurrent = model.recurrent
        self.target_to_output = cfg.target_to_output
        self.filters = cfg.conv_filters
        self.n_layers = cfg.n_conv_layers
        self.pad = cfg.kernel_size // 2
        with torch.no_grad():
            self.register_buffer("scale", model.scale.clone())
            convs = list(model.convs)
            # Layer i >= 1 sees [h, raw]: split its weight into the h part and the raw part.
            self.register_buffer("w0", convs[0].weight.clone())
            self.register_buffer("b0", convs[0].bias.clone())
            self.register_buffer(
                "w_h",
                torch.stack([c.weight[:, : self.filters] for c in convs[1:]])
                if len(convs) > 1
                else torch.zeros(0),
            )
            raw_w = [c.weight[:, self.filters :] for c in convs[1:]]
            raw_b = [c.bias for c in convs[1:]]
            self.register_buffer("w_raw", torch.cat(raw_w) if raw_w else torch.zeros(0))
            self.register_buffer("b_raw", torch.cat(raw_b) if raw_b else torch.zeros(0))
            bn = model.norm
            a = bn.weight / torch.sqrt(bn.running_var + bn.eps)
            c = bn.bias - bn.running_mean * a
            # batch norm covers the conv features; the re-fed target passes unchanged
            a = torch.cat([a, torch.ones(TARGET_SIZE)])
            c = torch.cat([c, torch.zeros(TARGET_SIZE)])
            if isinstance(model.projection, nn.Linear):
                p = model.projection.weight
                in_w, in_b = p * a[None, :], p @ c
                self.low_rank = True
            else:
                in_w, in_b = None, None
                self.low_rank = False
            if self.recurrent:
                rnns = (model.direction_rnn, model.speed_rnn)
                w_ih = torch.cat([r.weight_ih_l0 for r in rnns])
                b = torch.cat([r.bias_ih_l0 + r.bias_hh_l0 for r in rnns])
                self.register_buffer("w_hh_d", model.direction_rnn.weight_hh_l0.t().contiguous())
                self.register_buffer("w_hh_s", model.speed_rnn.weight_hh_l0.t().contiguous())
            else:
                rnns_lin = (model.direction_rnn[0], model.speed_rnn[0])
                w_ih = torch.cat([r.weight for r in rnns_lin])
                b = torch.cat([r.bias for r in rnns_lin])
            if self.low_rank:
                self.register_buffer("proj_w", in_w.t().contiguous())  # (F, r)
                self.register_buffer("proj_b", in_b.clone())
                self.register_buffer("gate_w", w_ih.t().contiguous())  # (r, G)
                self.register_buffer("gate_b", b.clone())
            else:
                self.register_buffer("proj_w", (w_ih * a[None, :]).t().contiguous())  # (F, G)
                self.register_buffer("proj_b", w_ih @ c + b)
        self.size = cfg.lstm_size

    def _features(self, state: torch.Tensor) -> torch.Tensor:
        x = state * self.scale
        n = x.shape[0]
        raw = x.reshape(n * 2, 1, STATE_WIDTH)
        h = torch.tanh(F.conv1d(raw, self.w0, self.b0, padding=self.pad))
        if self.n_layers > 1:
            skip = F.conv1d(raw, self.w_raw, self.b_raw, padding=self.pad)
            skip = skip.reshape(n * 2, self.n_layers - 1, self.filters, STATE_WIDTH)
            for i in range(self.n_layers - 1):
                h = torch.tanh(F.conv1d(h, self.w_h[i], None, padding=self.pad) + skip[:, i])
        z = torch.cat([h.reshape(n, -1), x[:, 1, SCAN_WIDTH:]], dim=1)
        gates = torch.addmm(self.proj_b, z, self.proj_w)
        if self.low_rank:
            gates = torch.addmm(self.gate_b, gates, self.gate_w)
        # (n, 8H) LSTM input gates, or (n, 2H) dense pre-activations; the scaled raw target
        return gates, x[:, 1, SCAN_WIDTH:]

    def forward(
        self, state: torch.Tensor, hidden: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        if state.dim() != 3:
            return self.model(state, hidden)
        pre, target = self._features(state)
        if not self.recurrent:
            d, s = torch.relu(pre).split(self.size, dim=1)
            return self._outputs(d, s, target) + (None,)
        if hidden is None:
            hidden = self.model.initial_hidden(state.shape[0])
        g_d, g_s = pre.split(4 * self.size, dim=1)
        hd, cd = _lstm_cell(g_d, hidden[:, 0], hidden[:, 1], self.w_hh_d)
        hs, cs = _lstm_cell(g_s, hidden[:, 2], hidden[:, 3], self.w_hh_s)
        new_hidden = torch.stack([hd, cd, hs, cs], dim=1)
        return self._outputs(hd, hs, target) + (new_hidden,)

    def _outputs(
        self, d: torch.Tensor, s: torch.Tensor, target: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        m = self.model
        logits, speed = m.direction_head(d), m.speed_head(s)
        if self.target_to_output:
            logits = logits + m.direction_skip(target)
            speed = speed + m.speed_skip(target)
        return logits, speed[:, 0]


def _lstm_cell(
    x_gates: torch.Tensor, h: torch.Tensor, c: torch.Tensor, w_hh_t: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    gates = torch.addmm(x_gates, h, w_hh_t)
    i, f, g, o = gates.chunk(4, dim=1)  # PyTorch's gate order
    c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
    return torch.sigmoid(o) * torch.tanh(c), c


class _StepOnly(nn.Module):
    """``net(state)`` with the hidden argument dropped (non-recurrent networks), for tracing."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        logits, speed, _ = self.net(state)
        return logits, speed


class TracedStep(InferenceWrapper):
    """A ``torch.jit.trace`` of one step (less Python overhead); sequences use ``model``."""

    def __init__(self, model: StateNetwork, net: nn.Module):
        super().__init__()
        self.model = model
        self.recurrent = model.recurrent
        example = torch.zeros(2, 2, STATE_WIDTH)
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")
            if self.recurrent:
                self.step = torch.jit.trace(
                    net, (example, model.initial_hidden(2)), check_trace=False
                )
            else:
                self.step = torch.jit.trace(_StepOnly(net), (example,), check_trace=False)

    def forward(
        self, state: torch.Tensor, hidden: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        if state.dim() != 3:
            return self.model(state, hidden)
        if not self.recurrent:
            logits, speed = self.step(state)
            return logits, speed, None
        if hidden is None:
            hidden = self.model.initial_hidden(state.shape[0])
        return self.step(state, hidden)


def fast_inference(model: StateNetwork, *, trace: bool = True) -> nn.Module:
    """An eval-only module with ``model``'s outputs (``forward(state, hidden=None)``), faster
    where a fast path exists; ``trace`` also compiles one step with ``torch.jit.trace`` (and
    ``deepmotion_plus``'s step at batch 1 with :class:`~deepmotion.models.fast_plus.FastPlus`)."""
    model.eval()
    net: nn.Module = FastDeepMotion(model) if isinstance(model, DeepMotionNet) else model
    if not trace:
        return net
    traced = TracedStep(model, net)
    return FastPlus(model, traced) if isinstance(model, PlusNet) else traced
