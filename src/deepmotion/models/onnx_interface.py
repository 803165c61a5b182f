"""The inputs and outputs of every exported ONNX graph: names, shapes and dtypes, one
definition that the exporter (:mod:`deepmotion.models.onnx_export`) names its graph with and
``deepmotion export --help`` prints (light: no torch or onnx). docs/using.md's table of them is
checked against the exported graphs by tests/export/test_onnx_interface.py.

Shapes are those of the default-sized networks (what ``deepmotion train`` writes); ``batch`` is
the dynamic batch axis. A network of other sizes has the same names and dtypes; its hidden
shape is in the file's metadata (``read_metadata(path)["hidden_shape"]``).
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

from deepmotion.models.names import METHODS, PLUS
from deepmotion.simulator.constants import N_BINS, STATE_WIDTH

BATCH = "batch"  # the name of the dynamic batch axis in every graph


@dataclass(frozen=True)
class GraphTensor:
    """One input or output of an exported graph."""

    name: str
    shape: tuple[str | int, ...]
    dtype: str
    meaning: str

    def shown(self) -> str:
        """``name [batch, 2, 721] float32``, as the docs' table and --help write it."""
        return f"{self.name} [{', '.join(map(str, self.shape))}] {self.dtype}"


STATE = GraphTensor(
    "state",
    (BATCH, 2, STATE_WIDTH),
    "float32",
    "the simulator state in raw metres (rows [z_{t-1}, tau_t], [z_t, tau_t])",
)
DIRECTION_LOGITS = GraphTensor(
    "direction_logits",
    (BATCH, N_BINS),
    "float32",
    "unnormalised log-probabilities of the 1-degree direction bins (world frame): head for "
    "argmax + 0.5 degrees",
)
SPEED = GraphTensor("speed_mps", (BATCH,), "float32", "the speed in m/s: clip at 0 before use")
HIDDEN_INPUT, HIDDEN_OUTPUT = "hidden", "hidden_out"

# The recurrent state of the default-sized recurrent networks, per episode: the LSTM's
# [h_direction, c_direction, h_speed, c_speed] of lstm_size 128 (DeepMotionConfig), and
# deepmotion_plus's last history - 1 = 3 scans (PlusConfig.history 4), each with a "filled"
# flag and the velocity commanded after it (360 + 3 columns).
HIDDEN_SHAPES: dict[str, tuple[int, ...]] = {
    "deepmotion_lstm": (4, 128),
    PLUS: (3, 363),
}


def hidden_tensors(hidden_shape: tuple[int, ...]) -> tuple[GraphTensor, GraphTensor]:
    """The recurrent state's input and output for one episode's state of ``hidden_shape``."""
    shape = (BATCH, *hidden_shape)
    return (
        GraphTensor(HIDDEN_INPUT, shape, "float32", "the recurrent state: zeros at the start"),
        GraphTensor(HIDDEN_OUTPUT, shape, "float32", "feed it back as hidden at the next step"),
    )


def graph_tensors(
    method: str, hidden_shape: tuple[int, ...] | None = None
) -> tuple[tuple[GraphTensor, ...], tuple[GraphTensor, ...]]:
    """The inputs and the outputs of ``method``'s exported graph, in order (a recurrent
    network's of ``hidden_shape``, by default the default-sized network's)."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    if method not in HIDDEN_SHAPES:
        return (STATE,), (DIRECTION_LOGITS, SPEED)
    hidden_in, hidden_out = hidden_tensors(hidden_shape or HIDDEN_SHAPES[method])
    return (STATE, hidden_in), (DIRECTION_LOGITS, SPEED, hidden_out)


def interface_text(width: int = 79) -> str:
    """Every method's graph and what its tensors mean, as ``export --help`` prints it (lines
    of at most ``width`` characters)."""

    def wrapped(text: str, indent: str = "", hanging: str = "    ") -> str:
        return textwrap.fill(
            text,
            width,
            initial_indent=indent,
            subsequent_indent=indent + hanging,
            break_on_hyphens=False,
        )

    lines = [
        wrapped(
            f"Inputs and outputs ({BATCH}: the dynamic batch axis; the shapes of the "
            "default-sized networks: a network of other sizes has its hidden shape in the "
            "file's metadata):",
            hanging="",
        )
    ]
    for method in METHODS:
        inputs, outputs = graph_tensors(method)
        lines.append(f"  {method}")
        lines.append(wrapped(f"in:  {', '.join(t.shown() for t in inputs)}", "    ", "     "))
        lines.append(wrapped(f"out: {', '.join(t.shown() for t in outputs)}", "    ", "     "))
    hidden_in, hidden_out = hidden_tensors(HIDDEN_SHAPES["deepmotion_lstm"])
    for t in (STATE, DIRECTION_LOGITS, SPEED, hidden_in, hidden_out):
        lines.append(wrapped(f"{t.name}: {t.meaning}"))
    return "\n".join(lines)
