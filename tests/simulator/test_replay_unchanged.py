"""The replay mode is unchanged by the reactive crowd, number for number.

``data/replay_golden.json`` was written by the code before the crowd existed (commit 4dadf8e,
``SimConfig`` without ``crowd``): every baseline's per-episode figures on the synthetic scene
(everyone, 150-step episodes) and, step by step, sums of the observations (scans, people
positions and velocities, presence) seen by ``sfm`` and ``straight_line``. The same runs now
must give the same numbers: integers exactly, floats to 1e-12 relative (the last digits of a
sum move with the numpy build; ``tests.helpers.assert_same_numbers``), the float32 scans' sums
to 1e-7.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from deepmotion.data.scene import Scene
from deepmotion.evaluation.baselines import baseline_method, make_baseline
from deepmotion.evaluation.results import episode_rows
from deepmotion.simulator import ReplayBatch, SimConfig
from tests.helpers import assert_same_numbers

GOLDEN = json.loads((Path(__file__).parent / "data" / "replay_golden.json").read_text())
CONFIG = SimConfig(max_steps=150)


@pytest.mark.parametrize("key", sorted(GOLDEN["rows"]))
@pytest.mark.slow
def test_every_baseline_gives_the_same_episodes_as_before(synthetic_scene: Scene, key: str) -> None:
    assert synthetic_scene.usable_people == GOLDEN["people"]
    speed = synthetic_scene.mean_speed_mps()
    assert speed == GOLDEN["speed_mps"]
    records = baseline_method(key, train_speed_mps=speed).episodes(
        synthetic_scene, GOLDEN["people"], CONFIG
    )
    rows = json.loads(json.dumps(episode_rows(records)))
    assert all(row.pop("disturbance") is None for row in rows)  # null in replay, not 0
    for row in rows:  # added after the golden file (tests/evaluation/test_metrics.py)
        del row["pace"]
    assert_same_numbers(rows, GOLDEN["rows"][key])


@pytest.mark.parametrize("key", sorted(GOLDEN["trace"]))
@pytest.mark.slow
def test_the_observations_are_the_same_as_before(synthetic_scene: Scene, key: str) -> None:
    policy = make_baseline(key, train_speed_mps=synthetic_scene.mean_speed_mps())
    batch = ReplayBatch(synthetic_scene, GOLDEN["people"], CONFIG)
    policy.reset(batch.n)
    obs = batch.reset()
    trace = []
    while not batch.done:
        trace.append(
            [
                float(obs.state.astype(np.float64).sum()),
                float(np.nansum(obs.people_xy_m)),
                float(np.nansum(obs.people_velocity_mps)),
                int(obs.people_present.sum()),
            ]
        )
        obs = batch.step(policy.act(obs))
    # The scans are float32: a grazing beam's last bit moves its hit by micrometres (7e-9 of
    # the sum seen between numpy builds).
    assert_same_numbers(trace, GOLDEN["trace"][key], rel=1e-7)
