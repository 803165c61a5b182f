"""The network's inputs and labels: target encoding, the 2 x 721 state, direction bins."""

from __future__ import annotations

import numpy as np

from deepmotion.simulator.constants import N_BINS, STATE_WIDTH, TARGET_SIZE  # noqa: F401 (re-exported)


def direction_deg(vector: np.ndarray) -> np.ndarray:
    """Angle in [0, 360) degrees of (..., 2) vectors, counter-clockwise from world +x."""
    vector = np.asarray(vector, dtype=np.float64)
    return np.mod(np.degrees(np.arctan2(vector[..., 1], vector[..., 0])), 360.0)


def direction_bin(vector: np.ndarray, n_bins: int = N_BINS) -> np.ndarray:
    """Bin index ``floor(angle / (360 / n_bins))`` of (..., 2) vectors."""
    bins = np.floor(direction_deg(vector) / (360.0 / n_bins)).astype(np.int64)
    return np.mod(bins, n_bins)  # an angle that rounds up to 360.0 belongs to bin 0


def encode_target(
    robot_xy_m: np.ndarray, goal_xy_m: np.ndarray, n_bins: int = N_BINS
) -> np.ndarray:
    """The target (..., n_bins + 1): one-hot direction from robot to goal, then the distance (m).

    At the goal itself (zero distance) the direction is bin 0 by convention.
    """
    offset = np.asarray(goal_xy_m, dtype=np.float64) - np.asarray(robot_xy_m, dtype=np.float64)
    bins = direction_bin(offset, n_bins)
    out = np.zeros(offset.shape[:-1] + (n_bins + 1,), dtype=np.float32)
    np.put_along_axis(out, bins[..., None], 1.0, axis=-1)
    out[..., n_bins] = np.linalg.norm(offset, axis=-1)
    return out


def build_state(scan_prev_m: np.ndarray, scan_m: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The state (..., 2, 721): rows ``[z_{t-1}, tau_t]`` and ``[z_t, tau_t]``, float32."""
    top = np.concatenate([scan_prev_m, target], axis=-1)
    bottom = np.concatenate([scan_m, target], axis=-1)
    return np.stack([top, bottom], axis=-2).astype(np.float32)


def heading_to_unit(heading_deg: np.ndarray) -> np.ndarray:
    """Unit vectors (..., 2) of headings in degrees (world frame)."""
    rad = np.radians(np.asarray(heading_deg, dtype=np.float64))
    return np.stack([np.cos(rad), np.sin(rad)], axis=-1)
