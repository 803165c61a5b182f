"""Scenes (EWAP folders, with or without a map, four-column files, Stanford Drone Dataset
videos and Edinburgh tracks files): loading, agent kinds, resampling, checking, synthetic
generation, download."""

from deepmotion.data.obstacles import ObstacleMap
from deepmotion.data.scene import Scene, Track, load_scene, load_scenes

__all__ = ["ObstacleMap", "Scene", "Track", "load_scene", "load_scenes"]
