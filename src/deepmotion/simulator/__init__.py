"""The replay simulator: LiDAR, target encoding, batched episodes, training samples."""

from deepmotion.simulator.accounting import EpisodeRecord
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.encoding import build_state, direction_bin, encode_target
from deepmotion.simulator.lidar import LidarConfig, beam_directions, simulate_scan
from deepmotion.simulator.policy import Action, Observation, Policy
from deepmotion.simulator.replay import ReplayBatch
from deepmotion.simulator.samples import Samples, build_samples

__all__ = [
    "Action",
    "EpisodeRecord",
    "LidarConfig",
    "Observation",
    "Policy",
    "ReplayBatch",
    "Samples",
    "SimConfig",
    "beam_directions",
    "build_samples",
    "build_state",
    "direction_bin",
    "encode_target",
    "simulate_scan",
]
