"""Scenes (EWAP folders, with or without a map, and four-column files): loading, checking,
synthetic generation, download."""

from deepmotion.data.obstacles import ObstacleMap
from deepmotion.data.scene import Scene, Track, load_scene, load_scenes

__all__ = ["ObstacleMap", "Scene", "Track", "load_scene", "load_scenes"]
