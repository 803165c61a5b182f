"""Export a trained network to ONNX, for running it without PyTorch (e.g. with ONNX Runtime).

The graph's inputs and outputs (names, shapes, dtypes) are those of
:mod:`deepmotion.models.onnx_interface`: every network takes ``state`` (B, 2, 721) float32 in
raw metres and returns ``direction_logits`` (B, 360) (bin ``k`` covers ``[k, k + 1)`` degrees,
so head for ``argmax + 0.5`` degrees, as :class:`deepmotion.models.policy.NetworkPolicy`
does) and ``speed_mps`` (B,); the recurrent networks (``deepmotion_lstm`` and
``deepmotion_plus``) also take ``hidden`` (B, *hidden_shape), zeros at the start of an
episode, and return ``hidden_out``, fed back as ``hidden`` at the next step.

The batch axis is dynamic. The model's metadata (``metadata_props``) records ``method``,
``recurrent``, ``hidden_shape`` (JSON) and the heading convention. Exporting uses PyTorch's
TorchScript-based exporter (``torch.onnx.export(..., dynamo=False)``), which needs no extra
package; the dynamo exporter would need ``onnxscript``.
"""

from __future__ import annotations

import io
import json
import re
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from deepmotion.data.parsing import NOT_REGULAR, shown
from deepmotion.errors import DeepMotionError
from deepmotion.io import write_atomic
from deepmotion.models.names import PLUS
from deepmotion.models.onnx_interface import BATCH, HIDDEN_INPUT, graph_tensors
from deepmotion.models.onnx_plus import export_twin

if TYPE_CHECKING:  # pragma: no cover
    from deepmotion.models.base import StateNetwork

OPSET = 17
# The first opset at which a network exports, where it is later than the exporter's first
# (deepmotion_plus's aten::unflatten is exported from opset 13 on).
MIN_OPSET_OF = {PLUS: 13}
HEADING_CONVENTION = "heading_deg = argmax(direction_logits) + 0.5; speed_mps clipped at 0"


def _wrappers():
    import torch

    class Recurrent(torch.nn.Module):
        def __init__(self, net: torch.nn.Module):
            super().__init__()
            self.net = net

        def forward(self, state: torch.Tensor, hidden: torch.Tensor):
            return self.net(state, hidden)

    class Feedforward(torch.nn.Module):
        def __init__(self, net: torch.nn.Module):
            super().__init__()
            self.net = net

        def forward(self, state: torch.Tensor):
            logits, speed, _ = self.net(state)
            return logits, speed

    return Recurrent, Feedforward


def supported_opsets() -> range:
    """The opsets the installed PyTorch's TorchScript exporter writes (7 to 20 in torch 2.13)."""
    try:
        from torch.onnx import _constants

        low = int(_constants.ONNX_MIN_OPSET)
        high = int(
            getattr(_constants, "ONNX_TORCHSCRIPT_EXPORTER_MAX_OPSET", _constants.ONNX_MAX_OPSET)
        )
    except (ImportError, AttributeError):  # pragma: no cover - a torch that moved them
        low, high = 7, 20
    return range(low, high + 1)


def check_opset(opset: object, method: str | None = None) -> int:
    """``opset`` if the installed exporter writes it (and, given ``method``, that network
    exports at it); else a DeepMotionError saying which opsets can be used."""
    opsets = supported_opsets()
    first, last = opsets.start, opsets.stop - 1
    if isinstance(opset, bool) or not isinstance(opset, int) or opset not in opsets:
        raise DeepMotionError(
            f"--opset must be an ONNX opset the installed exporter writes, {first} to {last} "
            f"(default {OPSET}); got {opset}"
        )
    needed = MIN_OPSET_OF.get(method or "", first)
    if opset < needed:
        raise DeepMotionError(
            f"{method} cannot be exported at opset {opset}: its operators need opset {needed} "
            f"to {last} (default {OPSET})"
        )
    return opset


def onnx_bytes(
    model: StateNetwork, *, method: str, opset: int = OPSET, batch: int | None = None
) -> bytes:
    """The serialised ONNX model of ``model`` (in eval mode), with deepmotion's metadata.
    ``opset`` must be one :func:`check_opset` accepts for ``method``. ``batch``: None for the
    dynamic batch axis (what ``deepmotion export`` writes); a number for a graph of that batch
    size only, whose shapes are all known (ONNX Runtime folds more of it: the batch-1 step of
    :mod:`deepmotion.models.onnx_runtime`)."""
    import onnx
    import torch

    from deepmotion.simulator.encoding import STATE_WIDTH

    check_opset(opset, method)

    recurrent_cls, feedforward_cls = _wrappers()
    model = model.eval()
    traced_batch = 2 if batch is None else batch
    example_state = torch.zeros((traced_batch, 2, STATE_WIDTH), dtype=torch.float32)
    in_tensors, out_tensors = graph_tensors(method, model.hidden_shape())
    inputs = [t.name for t in in_tensors]
    outputs = [t.name for t in out_tensors]
    if bool(model.recurrent) != (HIDDEN_INPUT in inputs):
        raise DeepMotionError(
            f"a {'' if model.recurrent else 'non-'}recurrent network cannot be exported as "
            f"{method}, whose graph {'has no' if model.recurrent else 'has a'} recurrent state"
        )
    if model.recurrent:
        wrapper = recurrent_cls(export_twin(model)).eval()
        args = (example_state, model.initial_hidden(traced_batch))
    else:
        wrapper = feedforward_cls(export_twin(model)).eval()
        args = (example_state,)
    buffer = io.BytesIO()
    with warnings.catch_warnings(), torch.no_grad():
        # The TorchScript exporter is deprecated in favour of dynamo (which needs onnxscript).
        warnings.simplefilter("ignore")
        try:
            torch.onnx.export(
                wrapper,
                args,
                buffer,
                dynamo=False,
                input_names=inputs,
                output_names=outputs,
                dynamic_axes=None
                if batch is not None
                else {n: {0: BATCH} for n in inputs + outputs},
                opset_version=opset,
                do_constant_folding=True,
            )
        except torch.onnx.errors.OnnxExporterError as err:
            first = (str(err).splitlines() or [type(err).__name__])[0]
            raise DeepMotionError(
                f"{method} cannot be exported at opset {opset} ({first}); try a later --opset "
                f"(default {OPSET})"
            ) from None
    proto = onnx.load_from_string(buffer.getvalue())
    hidden_shape = model.hidden_shape()
    meta = {
        "method": method,
        "recurrent": json.dumps(bool(model.recurrent)),
        "hidden_shape": json.dumps(None if hidden_shape is None else list(hidden_shape)),
        "heading_convention": HEADING_CONVENTION,
        "producer": "deepmotion",
    }
    for key, value in meta.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(proto)
    return proto.SerializeToString()


def export_model(
    model: StateNetwork, out_path: str | Path, *, method: str, opset: int = OPSET
) -> Path:
    """Write ``model`` as ONNX to ``out_path`` (atomically); see the module doc for the graph."""
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".onnx":
        raise DeepMotionError("give an output path ending in .onnx", file=out_path)
    return write_atomic(out_path, onnx_bytes(model, method=method, opset=opset))


def export_checkpoint(checkpoint: str | Path, out_path: str | Path, *, opset: int = OPSET) -> Path:
    """Rebuild the network of a deepmotion checkpoint and write it as ONNX."""
    from deepmotion.models.checkpoint import load_checkpoint

    model, meta = load_checkpoint(checkpoint)
    return export_model(model, out_path, method=meta.method, opset=opset)


# A method name as results tables and reports show it (``deepmotion_lstm``, ``emp@onnx``).
METHOD_NAME = re.compile(r"[A-Za-z0-9_@.\-]{1,64}", re.ASCII)


def read_metadata(onnx_path: str | Path) -> dict[str, object]:
    """deepmotion's metadata of an exported model: method, recurrent, hidden_shape, ..."""
    import onnx

    path = Path(onnx_path)
    if path.exists() and not (path.is_file() or path.is_dir()):
        raise DeepMotionError(f"{NOT_REGULAR}; expected an ONNX file", file=path)
    try:
        proto = onnx.load(str(onnx_path), load_external_data=False)
    except Exception as err:  # onnx raises several unrelated types for unreadable files
        raise DeepMotionError(f"not a readable ONNX model ({err})", file=onnx_path) from None
    props = {p.key: p.value for p in proto.metadata_props}
    if props.get("producer") != "deepmotion":
        raise DeepMotionError("not an ONNX model exported by deepmotion", file=onnx_path)
    try:
        meta = {
            "method": props["method"],
            "recurrent": json.loads(props["recurrent"]),
            "hidden_shape": json.loads(props["hidden_shape"]),
            "heading_convention": props.get("heading_convention", ""),
        }
    except (KeyError, ValueError) as err:
        raise DeepMotionError(
            f"damaged deepmotion metadata ({type(err).__name__}: {err}); expected method, "
            "recurrent and hidden_shape as 'deepmotion export' writes them",
            file=onnx_path,
        ) from None
    if not METHOD_NAME.fullmatch(meta["method"]):
        raise DeepMotionError(
            f"damaged deepmotion metadata (method {shown(meta['method'], 40)}); expected a method "
            "name of letters, digits and _ @ . - (at most 64), as 'deepmotion export' writes it",
            file=onnx_path,
        )
    shape = meta["hidden_shape"]
    shape_ok = isinstance(shape, list) and all(
        isinstance(d, int) and not isinstance(d, bool) and d > 0 for d in shape
    )
    if not isinstance(meta["recurrent"], bool) or (
        not shape_ok if meta["recurrent"] else shape is not None
    ):
        raise DeepMotionError(
            f"damaged deepmotion metadata (recurrent {props['recurrent']}, hidden_shape "
            f"{props['hidden_shape']}); expected true with a list of positive sizes, or false "
            "with null",
            file=onnx_path,
        )
    return meta
