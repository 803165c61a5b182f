"""The simulator's sizes, choices and defaults that light modules need (no numpy): the
command line's --help and the ONNX interface (:mod:`deepmotion.models.onnx_interface`).
:mod:`deepmotion.simulator.encoding` and :class:`deepmotion.simulator.config.SimConfig` use
them."""

from __future__ import annotations

N_BINS = 360  # direction bins of 1 degree, world frame, counter-clockwise from +x
TARGET_SIZE = N_BINS + 1  # one-hot direction to the goal + distance in metres
STATE_WIDTH = N_BINS + TARGET_SIZE  # 721: a scan followed by the target

# How the other people move: as recorded ("replay"), or simulated by the social force model,
# making way for the robot ("reactive": deepmotion.simulator.crowd).
CROWD_MODES = ("replay", "reactive")
# The episode step limit by default (SimConfig.max_steps).
MAX_STEPS = 400
# The LiDAR range by default (SimConfig.lidar_range_m), the paper's.
LIDAR_RANGE_M = 30.0
