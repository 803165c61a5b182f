"""The simulated crowds by mode: ``SimConfig(crowd="power_law")`` is the reactive crowd moved
with the tuned time-to-collision power law; each mode's parameters by default
(``crowd_model_of``), what results.json records of them (``crowd_record``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from deepmotion import DeepMotionError
from deepmotion.data.scene import Scene
from deepmotion.evaluation.baselines import make_baseline
from deepmotion.pipeline.evaluate import crowd_record
from deepmotion.simulator import ReplayBatch, SimConfig
from deepmotion.simulator.constants import CROWD_MODES, SIMULATED_CROWDS
from deepmotion.simulator.crowd import CROWD_MODELS, CrowdConfig, ReactiveCrowd, crowd_parameters
from deepmotion.simulator.crowd_models import crowd_model_of
from deepmotion.simulator.orca_crowd import OrcaConfig
from deepmotion.simulator.recorded import recorded_episodes
from tests.simulator.test_crowd import _empty_scene, _walk


def _head_on(tmp_path: Path) -> Scene:
    """Person 1 (the robot's) walks +x along y = 1.5; person 2 walks -x along the same line."""
    rows = _walk(1, (0.0, 1.5), (0.5, 0.0), 21) + _walk(2, (10.0, 1.5), (-0.5, 0.0), 21)
    return _empty_scene(tmp_path, rows, "head_on")


def _drive(batch: ReplayBatch) -> np.ndarray:
    """Drive ``batch`` with the straight line at the goal; person 2's positions per step."""
    policy = make_baseline("straight_line_oracle")
    policy.reset(batch.n)
    obs = batch.observation()
    xy = []
    while not batch.done:
        obs = batch.step(policy.act(obs))
        crowd = batch.crowd
        xy.append(np.where(crowd.present[0][:, None], crowd.xy_m[0], np.nan)[0])
    return np.array(xy)


def test_the_power_law_mode_is_the_reactive_crowd_with_the_tuned_power_law(
    tmp_path: Path,
) -> None:
    scene = _head_on(tmp_path)
    sim = SimConfig(crowd="power_law", max_steps=40)
    batch = ReplayBatch(scene, [1], sim)
    assert isinstance(batch.crowd, ReactiveCrowd)
    assert batch.crowd_model == CROWD_MODELS["power_law"]
    assert batch.crowd_model.model == "power_law" and batch.crowd_model.power_law.k_m2 == 0.5
    assert batch.crowd_model.power_law.max_accel_mps2 == 2.0
    chosen = _drive(batch)
    # The same as the reactive mode given the power-law parameters (the Python way before).
    as_before = ReplayBatch(
        scene,
        [1],
        dataclasses.replace(sim, crowd="reactive"),
        crowd_model=CROWD_MODELS["power_law"],
    )
    assert np.array_equal(_drive(as_before), chosen, equal_nan=True)
    # Not the default reactive crowd: the person meets the robot otherwise.
    social = _drive(ReplayBatch(scene, [1], dataclasses.replace(sim, crowd="reactive")))
    assert social.shape == chosen.shape
    assert not np.allclose(social, chosen, equal_nan=True)


def test_in_the_power_law_crowd_the_person_steps_aside_earlier(tmp_path: Path) -> None:
    # Person 2 walks at the robot on a line 0.2 m off its own (a collision course: the discs
    # touch at 0.4 m). With the time to collision they react a step ahead of the tuned
    # distance repulsion (B = 0.1 m), and pass wider.
    rows = _walk(1, (0.0, 1.5), (0.5, 0.0), 21) + _walk(2, (10.0, 1.7), (-0.5, 0.0), 21)
    scene = _empty_scene(tmp_path, rows, "offset")

    def meeting(crowd: str) -> tuple[int, float]:
        batch = ReplayBatch(scene, [1], SimConfig(crowd=crowd, max_steps=40))
        xy = _drive(batch)
        aside = np.abs(np.nan_to_num(xy[:, 1] - 1.7)) > 0.05
        assert aside.any(), crowd
        (record,) = batch.records()
        return int(np.argmax(aside)), record.min_gap_m

    power_law, social = meeting("power_law"), meeting("reactive")
    assert power_law[0] < social[0]
    assert power_law[1] > social[1] + 0.05


def test_the_recorded_track_in_the_power_law_crowd(tmp_path: Path) -> None:
    scene = _head_on(tmp_path)
    (pl,) = recorded_episodes(scene, [1], SimConfig(crowd="power_law"))
    (sf,) = recorded_episodes(scene, [1], SimConfig(crowd="reactive"))
    assert np.array_equal(pl.path_xy_m, scene.track(1).xy_m)  # the track itself is replayed
    assert pl.disturbance is not None and pl.disturbance.near_people == 1
    assert pl.disturbance != sf.disturbance  # the people around it are the power-law crowd's


def test_each_simulated_mode_has_its_parameters_and_a_mismatch_is_refused(
    tmp_path: Path,
) -> None:
    assert CROWD_MODES == ("replay", "reactive", "power_law", "orca")
    assert set(SIMULATED_CROWDS) == set(CROWD_MODES) - {"replay"}
    assert crowd_model_of("reactive") == CrowdConfig() == crowd_model_of("orca")
    assert crowd_model_of("power_law") == CROWD_MODELS["power_law"]
    with pytest.raises(DeepMotionError, match="simulated crowd"):
        crowd_model_of("replay")
    scene = _head_on(tmp_path)
    with pytest.raises(DeepMotionError, match="power-law parameters"):
        ReplayBatch(scene, [1], SimConfig(crowd="power_law"), crowd_model=CrowdConfig())
    with pytest.raises(DeepMotionError, match="power_law"):
        SimConfig(crowd="powerlaw")


def test_results_record_the_parameters_of_each_crowd() -> None:
    replay, reactive = SimConfig(), SimConfig(crowd="reactive")
    power_law, orca = SimConfig(crowd="power_law"), SimConfig(crowd="orca")
    assert crowd_record(replay) == {}
    assert crowd_record(reactive) == {"crowd_model": crowd_parameters(CrowdConfig())}
    alone = crowd_record(power_law)
    assert alone == {"crowd_model": crowd_parameters(CROWD_MODELS["power_law"])}
    assert alone["crowd_model"]["model"] == "power_law"
    assert {**alone["crowd_model"]["power_law"], "head_on_sidestep": 0.0} == dataclasses.asdict(
        CROWD_MODELS["power_law"].power_law
    )
    every = crowd_record(replay, reactive, power_law, orca)
    assert every["crowd_model"] == crowd_parameters(CrowdConfig())  # the first one's
    assert set(every["crowd_models"]) == {"reactive", "power_law", "orca"}
    assert every["crowd_models"]["power_law"]["power_law"]["k_m2"] == 0.5
    assert every["crowd_models"]["orca"] == crowd_parameters(CrowdConfig())  # its rules
    assert every["orca_model"] == dataclasses.asdict(OrcaConfig())


def test_an_option_that_is_off_is_not_recorded() -> None:
    # results.json of a run without the group attraction is what it was before it existed.
    off = crowd_parameters(CrowdConfig())
    assert "group_attraction_per_s2" not in off
    assert "head_on_sidestep" not in off["power_law"]  # nor the power law's head-on sidestep
    off["power_law"]["head_on_sidestep"] = 0.0
    assert {**off, "group_attraction_per_s2": 0.0} == dataclasses.asdict(CrowdConfig())
    stepping = dataclasses.replace(
        CROWD_MODELS["power_law"],
        power_law=dataclasses.replace(CROWD_MODELS["power_law"].power_law, head_on_sidestep=0.5),
    )
    assert crowd_parameters(stepping)["power_law"]["head_on_sidestep"] == 0.5
    on = crowd_parameters(CrowdConfig(group_attraction_per_s2=2.0))
    assert on["group_attraction_per_s2"] == 2.0
