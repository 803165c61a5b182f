"""deepmotion: learning to navigate a robot through a crowd the way people do.

The pipeline follows the folders: ``data`` (EWAP scenes) -> ``simulator`` (replay, LiDAR) ->
``models`` (networks) -> ``training`` -> ``evaluation`` (closed loop, metrics, baselines) ->
``report``; ``cli`` ties them into the ``deepmotion`` command.
"""

from deepmotion.data.scene import Scene, Track, load_scene, load_scenes
from deepmotion.errors import DeepMotionError, DeepMotionWarning
from deepmotion.simulator.lidar import simulate_scan

__version__ = "0.1.0"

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
