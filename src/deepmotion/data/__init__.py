"""Scenes (EWAP folders, with or without a map, four-column files, Stanford Drone Dataset
videos and Edinburgh tracks files): loading, agent kinds, resampling, checking, synthetic
generation, download."""

from deepmotion.lazy import lazy_attributes

# Imported on first use, so that a light module of this package (paths, the command line's
# constants) does not import numpy.
__getattr__, __dir__ = lazy_attributes(
    __name__,
    {
        "ObstacleMap": "deepmotion.data.obstacles",
        **dict.fromkeys(("Scene", "Track", "load_scene", "load_scenes"), "deepmotion.data.scene"),
    },
)

__all__ = ["ObstacleMap", "Scene", "Track", "load_scene", "load_scenes"]
