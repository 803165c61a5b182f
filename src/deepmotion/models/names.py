"""The learned methods' keys (light: no torch, so the command line offers them as choices
without importing the networks; :mod:`deepmotion.models.registry` builds them)."""

from __future__ import annotations

# The paper's four networks (the reproduction) and our own planner, in training order.
PAPER_METHODS = ("deepmotion_lstm", "deepmotion_conv", "grp", "emp")
PLUS = "deepmotion_plus"
METHODS = (*PAPER_METHODS, PLUS)
# The methods driven with the detour by default (deepmotion.models.detour): our own planner.
# The paper's networks stay as published (they are the reproduction).
DETOUR_METHODS = (PLUS,)
# What runs a checkpoint's network (load_policy's runtime, --runtime): PyTorch (the default,
# the tables' own) or ONNX Runtime (deepmotion.models.onnx_runtime: within 1e-6, not the bits).
RUNTIMES = ("torch", "onnx")
