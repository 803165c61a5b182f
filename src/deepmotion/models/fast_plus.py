"""``deepmotion_plus``'s step at batch 1 (one robot, as on a robot), faster with the same
outputs bit for bit.

Where its batch-1 step spent its time (one thread, traced, ``deepmotion bench networks``):
mostly in the convolutions, and most of that in the three dilated ones, which PyTorch without
oneDNN (off at small batches, :func:`deepmotion.models.fast.small_batch_context`) runs on its
slow dilated path: ~200 us each, of which the matrix product is ~50 us and the rest a fill of
the bias one output channel at a time and a generic column copy. Here every convolution of
the network at batch 1 is that same matrix product, on columns taken as a strided view of the
circularly padded input: ``bias + weight (out, in * k) @ columns (in * k, width)``. It is
the call PyTorch's own native convolution makes (the same operands, the same BLAS ``gemm``, the
bias added in it), so the outputs are the same, bit for bit (tests/models/test_fast_plus.py),
and the network's own code runs unchanged around it (a copy of the network with its
convolution modules swapped, traced at batch 1): whatever :class:`PlusNet` decides, this
decides the same.

Other batch sizes run the general path (``general``), as before.
"""

from __future__ import annotations

import copy
import warnings

import torch
from torch import nn

from deepmotion.models.base import InferenceWrapper
from deepmotion.models.plus import PlusNet, circular_pad
from deepmotion.simulator.encoding import STATE_WIDTH


class ColumnConv1d(nn.Module):
    """``conv`` (an ``nn.Conv1d`` with a bias, without padding or groups) on one input
    (1, C, ``in_width``) padded circularly by ``pad``, as one matrix product (module
    docstring): the same outputs as ``conv`` on the padded input, bit for bit. The columns
    are a strided view of the padded input, copied once. ``baddbmm`` rather than ``addmm``:
    TorchScript splits an ``addmm`` into a product and a sum, which rounds differently. The
    weights are copied: build it again after changing them."""

    def __init__(self, conv: nn.Conv1d, in_width: int, pad: int = 0):
        super().__init__()
        if conv.groups != 1 or conv.padding != (0,) or conv.bias is None:
            raise ValueError(
                f"ColumnConv1d needs a Conv1d with a bias, no padding or groups: {conv}"
            )
        k, dilation, stride = conv.kernel_size[0], conv.dilation[0], conv.stride[0]
        self.in_shape = (1, conv.in_channels, in_width)
        self.pad = pad
        padded = in_width + 2 * pad
        self.out_width = (padded - dilation * (k - 1) - 1) // stride + 1
        # column (channel, tap) of output o: padded x[channel, o * stride + tap * dilation]
        self.columns_shape = (conv.in_channels, k, self.out_width)
        self.columns_stride = (padded, dilation, stride)
        self.matrix_shape = (1, conv.in_channels * k, self.out_width)
        weight = conv.weight.detach().reshape(1, conv.out_channels, -1).clone()
        self.register_buffer("weight", weight)
        bias = conv.bias.detach()[None, :, None].expand(-1, -1, self.out_width)
        self.register_buffer("bias", bias.clone())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if tuple(x.shape) != self.in_shape:
            raise ValueError(f"ColumnConv1d runs inputs {self.in_shape}, got {tuple(x.shape)}")
        padded = circular_pad(x, self.pad).contiguous()
        columns = padded.as_strided(self.columns_shape, self.columns_stride)
        return torch.baddbmm(self.bias, self.weight, columns.reshape(self.matrix_shape))


def _padded_inside(conv: nn.Module, x: torch.Tensor, pad: int) -> torch.Tensor:
    """:meth:`PlusNet.circular_conv` for the :class:`ColumnConv1d` layers, which pad."""
    if not isinstance(conv, ColumnConv1d) or conv.pad != pad:
        raise ValueError(f"expected a ColumnConv1d padding by {pad}, got {conv}")
    return conv(x)


def column_twin(model: PlusNet) -> PlusNet:
    """A copy of ``model`` (eval mode; the layers other than the convolutions shared) whose
    convolutions are :class:`ColumnConv1d`: it runs one state at a time."""
    c = model.config
    pad = c.kernel_size // 2
    twin = copy.copy(model)
    twin._modules = dict(model._modules)  # its own module table; the other modules shared
    twin.trunk = nn.ModuleList(
        ColumnConv1d(conv, c.n_beams, d * pad)
        for conv, d in zip(model.trunk, c.trunk_dilations, strict=True)
    )
    branch, width = [], c.n_beams
    for conv in model.branch:
        branch.append(ColumnConv1d(conv, width, pad))
        width = branch[-1].out_width
    twin.branch = nn.ModuleList(branch)
    twin.perception = ColumnConv1d(model.perception, c.n_beams)
    twin.circular_conv = _padded_inside
    return twin.eval()


class FastPlus(InferenceWrapper):
    """One step of ``model`` at batch 1 through a ``torch.jit.trace`` of its
    :func:`column_twin`, frozen (its weights snapshotted: build it again after changing
    them); other batch sizes and sequences through ``general`` (``model`` itself or a faster
    module with its outputs)."""

    def __init__(self, model: PlusNet, general: nn.Module):
        super().__init__()
        self.model = model.eval()
        self.general = general
        self.recurrent = True
        example = (torch.zeros(1, 2, STATE_WIDTH), model.initial_hidden(1))
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")  # the trace holds batch 1's shapes: it runs at 1
            traced = torch.jit.trace(column_twin(model), example, check_trace=False)
            # attributes inlined as constants; no numerics-changing folds (the same bits)
            self.single = torch.jit.freeze(traced.eval(), optimize_numerics=False)

    def forward(
        self, state: torch.Tensor, hidden: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        if state.dim() != 3 or state.shape[0] != 1:
            return self.general(state, hidden)
        if hidden is None:
            hidden = self.model.initial_hidden(1)
        return self.single(state, hidden)
