"""The methods and defaults of the pipeline's commands that their ``--help`` shows (light: no
numpy or torch; :mod:`deepmotion.pipeline.reproduce` and :mod:`deepmotion.pipeline.sweep` use
them)."""

from __future__ import annotations

from deepmotion.evaluation.row_keys import BASELINES
from deepmotion.models.names import METHODS as LEARNED

# Every learned method is trained in this order (the paper's four first); the sweep's methods
# are those and the baselines.
SWEEP_METHODS = (*LEARNED, *BASELINES)
# The seed of the split, the trainings and the bootstrap (ReproduceConfig.seed).
DEFAULT_SEED = 0
# The sweep's cells, OUT/cells/METHOD/seedK/FOLD/.
CELLS_DIR = "cells"

__all__ = ["CELLS_DIR", "DEFAULT_SEED", "LEARNED", "SWEEP_METHODS"]
