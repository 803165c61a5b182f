"""The simulator's sizes, choices and defaults that light modules need (no numpy): the
command line's --help and the ONNX interface (:mod:`deepmotion.models.onnx_interface`).
:mod:`deepmotion.simulator.encoding` and :class:`deepmotion.simulator.config.SimConfig` use
them."""

from __future__ import annotations

N_BINS = 360  # direction bins of 1 degree, world frame, counter-clockwise from +x
TARGET_SIZE = N_BINS + 1  # one-hot direction to the goal + distance in metres
STATE_WIDTH = N_BINS + TARGET_SIZE  # 721: a scan followed by the target

# How the other people move: as recorded ("replay"), or simulated, making way for the robot,
# by the social force model ("reactive": deepmotion.simulator.crowd), by the social force
# model with the time-to-collision power law ("power_law": the same crowd, tuned on training
# scenes, deepmotion.simulator.power_law) or by ORCA ("orca": deepmotion.simulator.orca_crowd,
# needs the orca extra).
CROWD_MODES = ("replay", "reactive", "power_law", "orca")
# The modes whose people are simulated (a crowd with a disturbance, a trace of its people).
SIMULATED_CROWDS = ("reactive", "power_law", "orca")
# The episode step limit by default (SimConfig.max_steps).
MAX_STEPS = 400
# The LiDAR range by default (SimConfig.lidar_range_m), the paper's.
LIDAR_RANGE_M = 30.0
# How the LiDAR casts the static map (LidarConfig.caster): "exact" (every beam against every
# wall disc, the default every table was made with) or "fast" (a per-map table of the walls
# along each beam, deepmotion.simulator.beam_table: within 5 mm sideways of the exact beam).
LIDAR_CASTERS = ("exact", "fast")
