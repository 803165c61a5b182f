"""deepmotion: learning to navigate a robot through a crowd the way people do.

The pipeline follows the folders: ``data`` (EWAP scenes) -> ``simulator`` (replay, LiDAR) ->
``models`` (networks) -> ``training`` -> ``evaluation`` (closed loop, metrics, baselines) ->
``report``; ``cli`` ties them into the ``deepmotion`` command.
"""

from deepmotion.errors import DeepMotionError, DeepMotionWarning
from deepmotion.lazy import lazy_attributes

__version__ = "0.1.0"

# Imported on first use: ``deepmotion --help`` imports this package and needs none of them.
__getattr__, __dir__ = lazy_attributes(
    __name__,
    {
        **dict.fromkeys(("Scene", "Track", "load_scene", "load_scenes"), "deepmotion.data.scene"),
        "simulate_scan": "deepmotion.simulator.lidar",
    },
)

__all__ = [
    "DeepMotionError",
    "DeepMotionWarning",
    "Scene",
    "Track",
    "__version__",
    "load_scene",
    "load_scenes",
    "simulate_scan",
]
