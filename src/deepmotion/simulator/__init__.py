"""The replay simulator: LiDAR, target encoding, batched episodes, training samples."""

from deepmotion.lazy import lazy_attributes

# Imported on first use, so that a light module of this package (the crowd modes the command
# line offers) does not import numpy and scipy.
__getattr__, __dir__ = lazy_attributes(
    __name__,
    {
        "EpisodeRecord": "deepmotion.simulator.accounting",
        "SimConfig": "deepmotion.simulator.config",
        **dict.fromkeys(
            ("build_state", "direction_bin", "encode_target"), "deepmotion.simulator.encoding"
        ),
        **dict.fromkeys(
            ("LidarConfig", "beam_directions", "simulate_scan"), "deepmotion.simulator.lidar"
        ),
        **dict.fromkeys(("Action", "Observation", "Policy"), "deepmotion.simulator.policy"),
        "ReplayBatch": "deepmotion.simulator.replay",
        **dict.fromkeys(("Samples", "build_samples"), "deepmotion.simulator.samples"),
    },
)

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
