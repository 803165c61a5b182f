"""The non-learned methods' keys (light: no numpy, so the command line offers them as
choices without importing the baselines; :mod:`deepmotion.evaluation.baselines` runs them)."""

from __future__ import annotations

BASELINES = ("dwa", "sfm", "straight_line", "straight_line_oracle", "human_replay")
