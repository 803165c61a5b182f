"""The replaced people's own mean speeds, for the privileged baselines (``sfm``, ``dwa``,
``straight_line_oracle``)."""

from __future__ import annotations

import numpy as np

from deepmotion.simulator.policy import Observation


class PersonSpeeds:
    """``Scene.person_speed_mps`` of each episode's replaced person (m/s, (N,)), looked up
    once per batch (a new scene or new people start a new lookup)."""

    def __init__(self) -> None:
        self._key: tuple | None = None
        self._speed = np.zeros(0)

    def __call__(self, obs: Observation) -> np.ndarray:
        key = (obs.scene.name, tuple(int(p) for p in obs.person_ids))
        if key != self._key:
            self._speed = np.array([obs.scene.person_speed_mps(int(p)) for p in obs.person_ids])
            self._key = key
        return self._speed
