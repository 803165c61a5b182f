"""The robot knows its static map: the network reads the people, not the walls.

A robot that navigates a mapped place usually knows the map and where it is on it. The
returns of its scan that the map explains can then be told from the others (the people) by
casting the map alone from where the robot stands: a beam whose return lies within
5 cm of the map's own return (or beyond it) hit the map
(:func:`deepmotion.simulator.lidar.without_map_returns`). With
``known_map`` on (a decision setting of ``deepmotion_plus``: no weight depends on it),
:class:`KnownMapPolicy` reads those beams as "nothing within range" in the current scan the
network is given; the people in front of a wall are kept. Walls are then left to the detour
(which reads the full scan: it wraps this policy) and to the simulator's wall stop.

Why: a network trained on places without a map (most of the many-scene training set: UCY,
the Stanford Drone videos, Edinburgh) has seen scans of people only; in a mapped place it
reads the walls as a dense crowd and slows to a crawl (seq_eth held out: median pace 2.7 of
the person's; with the map taken out of its scan, 1.4). A scene without a map is unchanged.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from deepmotion.simulator.encoding import N_BINS
from deepmotion.simulator.lidar import LidarConfig, scan_batch, scene_walls, without_map_returns
from deepmotion.simulator.policy import Action, Observation, Policy


def people_only_scans(observation: Observation) -> np.ndarray:
    """The current scans (N, 360) of ``observation.state`` with the returns that the scene's
    map explains (cast from ``observation.robot_xy_m``) set to the LiDAR's range."""
    scans = np.array(observation.state[:, 1, :N_BINS], dtype=np.float32, copy=True)
    walls = scene_walls(observation.scene)
    if len(walls) == 0:
        return scans
    n = len(scans)
    config = LidarConfig(n_beams=N_BINS, range_m=observation.lidar_range_m)
    map_only = scan_batch(
        walls,
        np.asarray(observation.robot_xy_m, dtype=np.float64),
        np.zeros((n, 0, 2)),
        np.zeros((n, 0), dtype=bool),
        config,
    )
    return without_map_returns(scans, map_only, observation.lidar_range_m)


class KnownMapPolicy:
    """``policy`` (a network's) given the scans with the map's returns taken out (module
    docstring); everything else of the observation as it is."""

    def __init__(self, policy: Policy):
        self.policy = policy
        self.name = policy.name

    def reset(self, n_episodes: int) -> None:
        self.policy.reset(n_episodes)

    def act(self, observation: Observation) -> Action:
        if len(scene_walls(observation.scene)) == 0:
            return self.policy.act(observation)
        state = np.array(observation.state, dtype=np.float32, copy=True)
        state[:, 1, :N_BINS] = people_only_scans(observation)
        return self.policy.act(dataclasses.replace(observation, state=state))


def with_known_map(policy: Policy, known_map: bool) -> Policy:
    """``policy`` in a :class:`KnownMapPolicy` if ``known_map``; else ``policy`` itself."""
    return KnownMapPolicy(policy) if known_map else policy
