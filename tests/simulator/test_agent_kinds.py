"""Other agents (an SDD biker): in every scan and in the contact counts as a moving obstacle,
never replaced by the robot, never in a split, never in the training samples."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deepmotion import load_scene, simulate_scan
from deepmotion.data.scene import Scene
from deepmotion.data.split import split_people
from deepmotion.errors import DeepMotionError
from deepmotion.simulator import Action, ReplayBatch
from deepmotion.simulator.samples import build_samples
from tests.helpers import sdd_walk, write_sdd_video

WALKER, OTHER, BIKER = 0, 1000, 2000  # SDD tracks 0, 1, 2 (piece 0 of each)


def _scene(tmp_path: Path) -> Scene:
    """Pedestrian 0 walks +x from (5, -10) m at 1.5 m/s (1 px per frame, 0.05 m per px);
    pedestrian 1 walks far away; the biker stands at (8, -10) m, on pedestrian 0's path."""
    rows = sdd_walk(0, range(0, 241), (100, 200), (1, 0))
    rows += sdd_walk(1, range(0, 241), (100, 800), (1, 0))
    rows += sdd_walk(2, range(0, 241), (160, 200), (0, 0), label="Biker")
    return load_scene(write_sdd_video(tmp_path / "sdd", "gates", "video2", rows))


def test_a_biker_is_in_the_scan_and_the_contacts_but_never_replaced(tmp_path: Path) -> None:
    scene = _scene(tmp_path)
    assert scene.track(BIKER).kind == "biker"
    assert scene.people == [WALKER, OTHER] and scene.other_agents == [BIKER]
    assert scene.usable_people == [WALKER, OTHER]

    # The scan of the robot that replaces pedestrian 0 sees the biker 3 m ahead (disc 0.2 m).
    scan = simulate_scan(scene, 0, np.array([5.0, -10.0]), exclude=WALKER)
    assert scan[0] == pytest.approx(2.8, abs=1e-6)
    batch = ReplayBatch(scene, [WALKER])
    assert batch.observation().state[0, 1, 0] == pytest.approx(2.8, abs=1e-6)
    # Walking straight at 1.5 m/s, the robot runs into the biker: one contact event.
    while not batch.done:
        batch.step(Action(heading_deg=np.zeros(1), speed_mps=np.full(1, 1.5)))
    assert batch.contacts.tolist() == [1]

    # Never an episode, never in a split, never a training sample.
    with pytest.raises(DeepMotionError, match=r"agents 2000 \(biker\) are not pedestrians"):
        ReplayBatch(scene, [BIKER])
    split = split_people([scene], seed=0, train_fraction=0.5)
    assert {p for _, p in split.train + split.test} == {WALKER, OTHER}
    samples = build_samples(scene, scene.agents)
    assert sorted(samples.person_id.tolist()) == [WALKER, OTHER]
    # ... yet it is in the pedestrians' training scans: pedestrian 0's first scan sees it.
    first = samples.scan_m[samples.offsets[list(samples.person_id).index(WALKER)]]
    assert first[0] == pytest.approx(2.8, abs=1e-5)


def test_the_gym_environment_never_replaces_a_biker(tmp_path: Path) -> None:
    pytest.importorskip("gymnasium")
    from deepmotion.envs.crowd_replay import CrowdReplayEnv

    scene = _scene(tmp_path)
    env = CrowdReplayEnv(scene)
    assert sorted(env.people) == [WALKER, OTHER]
    with pytest.raises(DeepMotionError, match="no usable person"):
        CrowdReplayEnv(scene, people=[BIKER])
