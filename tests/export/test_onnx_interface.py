"""docs/using.md's table of the exported graphs' inputs and outputs, and export --help, agree
with every exportable method's exported ONNX file (names, shapes and dtypes), so a control
loop written from the docs feeds every input."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")
onnx = pytest.importorskip("onnx")

from deepmotion.cli.main import main  # noqa: E402
from deepmotion.models.onnx_export import onnx_bytes  # noqa: E402
from deepmotion.models.onnx_interface import graph_tensors, interface_text  # noqa: E402
from deepmotion.models.registry import METHODS, build_model  # noqa: E402

USING = Path(__file__).resolve().parents[2] / "docs" / "using.md"
MARKER = "<!-- onnx-interface"
TENSOR = re.compile(r"`(\w+)` \[([^\]]*)\] (\w+)")

Tensors = list[tuple[str, tuple[object, ...], str]]


def _tensors(cell: str) -> Tensors:
    """``name [batch, 2, 721] float32; ...`` -> [(name, ("batch", 2, 721), "float32"), ...]"""
    found = [
        (name, tuple(int(d) if d.strip().isdigit() else d.strip() for d in dims.split(",")), dtype)
        for name, dims, dtype in TENSOR.findall(cell)
    ]
    assert len(found) == cell.count(";") + 1, f"unreadable cell {cell!r}"
    return found


def docs_table() -> dict[str, tuple[Tensors, Tensors]]:
    """The table after the marker in docs/using.md: {method: (inputs, outputs)}."""
    lines = USING.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(MARKER))
    assert lines[start + 1].startswith("| method | inputs | outputs |")
    rows = {}
    for line in lines[start + 3 :]:
        if not line.startswith("|"):
            break
        method, inputs, outputs = (c.strip() for c in line.strip("|").split("|"))
        rows[method.strip("`")] = (_tensors(inputs), _tensors(outputs))
    return rows


def exported_graph(method: str) -> tuple[Tensors, Tensors]:
    """The inputs and outputs of the exported default-sized network of ``method``."""
    torch.manual_seed(0)
    proto = onnx.load_from_string(onnx_bytes(build_model(method), method=method))

    def described(values) -> Tensors:
        out = []
        for v in values:
            t = v.type.tensor_type
            dims = tuple(d.dim_param or d.dim_value for d in t.shape.dim)
            out.append((v.name, dims, str(onnx.helper.tensor_dtype_to_np_dtype(t.elem_type))))
        return out

    return described(proto.graph.input), described(proto.graph.output)


def defined(method: str) -> tuple[Tensors, Tensors]:
    """``deepmotion.models.onnx_interface``'s graph of ``method``."""
    return tuple([(t.name, t.shape, t.dtype) for t in side] for side in graph_tensors(method))  # type: ignore[return-value]


@pytest.fixture(scope="module")
def exported() -> dict[str, tuple[Tensors, Tensors]]:
    return {method: exported_graph(method) for method in METHODS}


@pytest.mark.slow
def test_the_docs_table_is_every_methods_exported_graph(exported) -> None:
    table = docs_table()
    assert list(table) == list(METHODS)
    for method in METHODS:
        assert table[method] == exported[method], method


@pytest.mark.slow
def test_the_interface_definition_is_the_exported_graph(exported) -> None:
    for method in METHODS:
        assert defined(method) == exported[method], method
    # deepmotion_plus carries its state too (the docs once said only the LSTM did).
    inputs, outputs = exported["deepmotion_plus"]
    assert [n for n, _, _ in inputs] == ["state", "hidden"] and outputs[-1][0] == "hidden_out"


def test_export_help_prints_the_interface(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["export", "--help"])
    shown = " ".join(capsys.readouterr().out.split())
    assert " ".join(interface_text().split()) in shown
    for method in METHODS:
        for side in graph_tensors(method):
            for tensor in side:
                assert tensor.shown() in shown


def test_the_table_reader_sees_a_wrong_cell() -> None:
    assert _tensors("`state` [batch, 2, 721] float32") == [("state", ("batch", 2, 721), "float32")]
    with pytest.raises(AssertionError):
        _tensors("`state` [batch, 2, 721] float32; `hidden` (batch, 4) float32")
