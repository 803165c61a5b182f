"""The power-law (time-to-collision) interaction and the reactive crowd that uses it."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from deepmotion import DeepMotionError
from deepmotion.data.scene import Scene
from deepmotion.simulator import ReplayBatch, SimConfig
from deepmotion.simulator.crowd import CrowdConfig, ReactiveCrowd, plan_crowd
from deepmotion.simulator.power_law import PowerLawConfig, power_law_force, time_to_collision
from deepmotion.simulator.recorded import recorded_episodes
from deepmotion.simulator.social_force import social_force
from tests.simulator.test_crowd import _empty_scene, _run_crowd, _walk

POWER_LAW = CrowdConfig(model="power_law", power_law=PowerLawConfig(sidestep_factor=0.5))
R_M = 0.4  # two people's discs touch at this centre distance


def _one_pair(config: PowerLawConfig, x, v_i, x_j, v_j, radius: float = R_M) -> np.ndarray:
    """The acceleration on one agent at ``x`` moving at ``v_i`` from one other."""
    return power_law_force(
        config,
        np.array([x], float),
        np.array([v_i], float),
        np.array([[x_j]], float),
        np.array([[v_j]], float),
        np.ones((1, 1), bool),
        radius,
    )[0]


def test_people_moving_apart_feel_nothing_however_close() -> None:
    config = PowerLawConfig()
    # 0.5 m apart (centres), walking away from each other, and side by side at one speed.
    assert np.all(_one_pair(config, (0.5, 0), (1.3, 0), (0, 0), (-1.3, 0)) == 0.0)
    assert np.all(_one_pair(config, (0, 0.5), (1.3, 0), (0, 0), (1.3, 0)) == 0.0)
    # Approaching but passing wide (their lines never come within 0.4 m): nothing either.
    assert np.all(_one_pair(config, (3, 1.0), (-1.3, 0), (0, 0), (0, 0)) == 0.0)
    # The same two approaching on one line: pushed back.
    f = _one_pair(config, (2.0, 0), (-1.3, 0), (0, 0), (1.3, 0))
    assert f[0] > 0.1 and abs(f[1]) < 1e-12


def test_the_force_is_minus_the_gradient_of_the_energy() -> None:
    # F = -grad_x E(tau(x)), E = k / tau^2 exp(-tau / tau0), checked by central differences.
    config = PowerLawConfig(k_m2=1.5, tau0_s=3.0, max_accel_mps2=1e9)
    x, v = np.array([3.0, 0.3]), np.array([-1.1, -0.05])  # they would touch in about 2.4 s
    assert 2.0 < float(time_to_collision(x, v, R_M)[0]) < 3.0

    def energy(xy: np.ndarray) -> float:
        tau = float(time_to_collision(xy, v, R_M)[0])  # inf: no collision ahead
        return config.k_m2 / tau**2 * math.exp(-tau / config.tau0_s)

    h = 1e-6
    grad = np.array([(energy(x + e) - energy(x - e)) / (2 * h) for e in np.eye(2) * h])
    f = _one_pair(config, x, v, (0, 0), (0, 0))
    assert np.linalg.norm(f) > 0.05
    np.testing.assert_allclose(f, -grad, rtol=1e-5)


def _pair_loop(config: PowerLawConfig, xy, vel, oxy, ovel, present, radius, weight) -> np.ndarray:
    """The force of :func:`power_law_force` one pair at a time, in plain Python floats."""
    out = np.zeros_like(xy)
    for i in range(len(xy)):
        fx = fy = braking = 0.0
        side_x = side_y = 0.0  # the head-on sidestep: each push turned anticlockwise, gated
        speed = math.hypot(*vel[i])
        hx, hy = vel[i] / max(speed, 1e-9)
        for j in range(oxy.shape[1]):
            if not present[i, j]:
                continue
            x = xy[i] - oxy[i, j]
            v = vel[i] - ovel[i, j]
            a, b = v @ v, x @ v
            c = x @ x - radius[i, j] ** 2
            disc = b * b - a * c
            if b >= 0 or c <= 0 or disc <= 0 or a <= 1e-12 or math.hypot(*x) >= config.sensing_m:
                continue
            tau = (-b - math.sqrt(disc)) / a
            s = -config.k_m2 * math.exp(-tau / config.tau0_s) / (a * tau**2)
            s *= 2 / tau + 1 / config.tau0_s
            f = s * (v - (a * x - b * v) / math.sqrt(disc))
            f *= min(1.0, config.max_accel_mps2 / max(math.hypot(*f), 1e-12)) * weight[i, j]
            fx, fy = fx + f[0], fy + f[1]
            braking += max(-(f[0] * hx + f[1] * hy), 0.0)
            miss = math.sqrt(max(radius[i, j] ** 2 - disc / a, 0.0))  # at closest approach
            gate = max(1.0 - miss / radius[i, j], 0.0)
            side_x -= config.head_on_sidestep * gate * f[1]
            side_y += config.head_on_sidestep * gate * f[0]
        out[i] = (
            fx + config.sidestep_factor * braking * hy + side_x,
            fy - config.sidestep_factor * braking * hx + side_y,
        )
    return out


def test_the_vectorised_force_equals_a_loop_over_pairs() -> None:
    rng = np.random.default_rng(3)
    m, p = 40, 7
    xy = rng.uniform(0, 6, (m, 2))
    vel = rng.normal(0, 1.0, (m, 2))
    oxy = rng.uniform(0, 6, (m, p, 2))
    ovel = rng.normal(0, 1.0, (m, p, 2))
    present = rng.random((m, p)) < 0.8
    oxy[~present] = np.nan  # absent others may be NaN
    radius = rng.choice([0.4, 0.45], (m, p))
    weight = rng.choice([0.3, 1.0], (m, p))
    config = PowerLawConfig(
        k_m2=2.0,
        tau0_s=2.5,
        sensing_m=5.0,
        max_accel_mps2=4.0,
        sidestep_factor=0.5,
        head_on_sidestep=0.7,
    )
    got = power_law_force(config, xy, vel, oxy, ovel, present, radius, weight=weight)
    want = _pair_loop(config, xy, vel, np.nan_to_num(oxy), ovel, present, radius, weight)
    assert np.abs(got).sum() > 1.0  # some pairs interact
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)
    plain = dataclasses.replace(config, head_on_sidestep=0.0)
    assert (
        np.abs(
            got - power_law_force(plain, xy, vel, oxy, ovel, present, radius, weight=weight)
        ).max()
        > 1e-3
    )


def test_the_head_on_sidestep_acts_on_a_line_of_approach_and_fades_off_it() -> None:
    on = PowerLawConfig(k_m2=0.5, max_accel_mps2=2.0, head_on_sidestep=1.0)
    off = dataclasses.replace(on, head_on_sidestep=0.0)
    # Exactly head on: the plain push only brakes (-x); the sidestep adds as much to the right
    # of the walker (-y when walking +x), and to the right of the other one (+y).
    plain = _one_pair(off, (0, 0), (1.3, 0), (3, 0), (-1.3, 0))
    push = _one_pair(on, (0, 0), (1.3, 0), (3, 0), (-1.3, 0))
    assert plain[0] < -0.05 and abs(plain[1]) < 1e-12
    np.testing.assert_allclose(push, [plain[0], plain[0]], rtol=1e-12)
    other = _one_pair(on, (3, 0), (-1.3, 0), (0, 0), (1.3, 0))
    assert other[1] > 0.05
    # A standing person approached on their line steps to the right of the push they feel.
    standing = _one_pair(on, (3, 0), (0, 0), (0, 0), (1.3, 0))
    assert standing[0] > 0 and standing[1] > 0.5 * standing[0]
    # Lines that miss by half the combined radius: half the sidestep; by nearly all: almost none.
    for miss, share in ((0.2, 0.5), (0.39, 0.025)):
        a = _one_pair(on, (0, 0), (1.3, 0), (3, miss), (-1.3, 0))
        b = _one_pair(off, (0, 0), (1.3, 0), (3, miss), (-1.3, 0))
        np.testing.assert_allclose(a - b, share * np.array([-b[1], b[0]]), rtol=1e-9, atol=1e-15)


def test_a_negative_head_on_sidestep_is_refused_in_one_line() -> None:
    for value in (-0.5, math.inf, math.nan):
        with pytest.raises(DeepMotionError, match="finite numbers >= 0"):
            CrowdConfig(model="power_law", power_law=PowerLawConfig(head_on_sidestep=value))


def test_two_people_walking_head_on_pass_without_contact(tmp_path: Path) -> None:
    rows = _walk(1, (0.0, 5.0), (0.5, 0.0), 21) + _walk(2, (10.0, 5.0), (-0.5, 0.0), 21)
    scene = _empty_scene(tmp_path, rows)
    crowd, xy = _run_crowd(scene, 60, POWER_LAW)
    gap = np.linalg.norm(xy[:, 0] - xy[:, 1], axis=-1)
    both = np.isfinite(gap)
    assert both.sum() > 10
    assert gap[both].min() > CrowdConfig().forces.person_d_m  # never touched
    assert crowd.reached[0].all()  # both reached their goals, on the far side
    assert np.nanmax(np.abs(xy[..., 1] - 5.0)) > 0.1  # they stepped aside


def test_time_to_collision_turns_people_before_the_distance_term_would(tmp_path: Path) -> None:
    # 6 m apart, on lines 0.2 m apart, walking at each other at 1.25 m/s: they would touch
    # in about 2.2 s. The distance repulsion (A exp((0.4 - 6) / 0.1)) is ~1e-24 m/s^2 there.
    rows = _walk(1, (0.0, 5.0), (0.5, 0.0), 25) + _walk(2, (6.0, 5.2), (-0.5, 0.0), 25)
    scene = _empty_scene(tmp_path, rows)
    forces = CrowdConfig().forces
    repulsion = social_force(
        dataclasses.replace(forces, kappa_per_s=0.0),
        np.array([[0.0, 5.0]]),
        np.array([[1.25, 0.0]]),
        np.array([[12.0, 5.0]]),
        np.array([1.25]),
        np.array([[[6.0, 5.2]]]),
        np.ones((1, 1), bool),
        None,
        sidestep=CrowdConfig().sidestep_factor,
    )
    assert np.abs(repulsion).max() < 1e-12
    steps = 2  # 0.8 s: still 4 m apart
    _, plain = _run_crowd(scene, steps, CrowdConfig())
    _, anticipating = _run_crowd(scene, steps, POWER_LAW)
    assert np.linalg.norm(anticipating[-1, 0] - anticipating[-1, 1]) > 3.5
    # Without anticipation both walk their recorded lines; with it they already moved apart.
    np.testing.assert_allclose(plain[:, :, 1], [[5.0, 5.2]] * (steps + 1), atol=1e-9)
    lateral_gap = anticipating[-1, 1, 1] - anticipating[-1, 0, 1]
    assert lateral_gap > 0.2 + 0.005  # 0.011 m more after 0.8 s


def test_the_robot_is_felt_at_its_actual_velocity(tmp_path: Path) -> None:
    # A person walks +x at a robot 5 m ahead: a robot driving at them is avoided earlier
    # than one standing (time to collision about 2 s against 4 s).
    rows = _walk(1, (0.0, 5.0), (0.5, 0.0), 30) + [(0, 9, 5.0, 5.1), (100, 9, 5.0, 5.1)]
    scene = _empty_scene(tmp_path, rows)

    def lateral(robot_v: float) -> float:
        plan = plan_crowd(scene, np.array([0]), np.array([9]), 20, POWER_LAW)
        crowd = ReactiveCrowd(scene, plan, POWER_LAW, SimConfig())
        robot = np.array([[5.0, 5.1]])
        for _ in range(2):
            crowd.step(robot, np.array([[robot_v, 0.0]]), np.ones(1, bool))
            robot = robot + [[0.4 * robot_v, 0.0]]
        return abs(float(crowd.xy_m[0, 0, 1]) - 5.0)

    assert lateral(-1.25) > 2 * lateral(0.0) > 0.0


def test_replay_is_unchanged_by_the_crowd_model(synthetic_scene: Scene) -> None:
    # In replay the crowd model is never used: the same records, number for number (the
    # golden file of test_replay_unchanged.py checks replay against the code before the crowd).
    people = list(synthetic_scene.usable_people)[:12]
    config = SimConfig(max_steps=60)
    batch = ReplayBatch(synthetic_scene, people, config, crowd_model=POWER_LAW)
    assert batch.crowd is None
    before = recorded_episodes(synthetic_scene, people, config)
    after = recorded_episodes(synthetic_scene, people, config, crowd_model=POWER_LAW)
    assert repr(before) == repr(after)
    reactive = SimConfig(max_steps=60, crowd="reactive")
    plain = recorded_episodes(synthetic_scene, people, reactive)
    anticipating = recorded_episodes(synthetic_scene, people, reactive, crowd_model=POWER_LAW)
    assert repr(plain) != repr(anticipating)  # the model is used in the reactive crowd


def test_the_default_crowd_is_still_the_social_force_alone() -> None:
    assert CrowdConfig().model == "social_force"
    with pytest.raises(DeepMotionError, match="model"):
        CrowdConfig(model="social-force")
    with pytest.raises(DeepMotionError):
        CrowdConfig(power_law=PowerLawConfig(k_m2=-1.0))


def test_crowd_calibrate_and_tune_take_the_power_law_model(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    from deepmotion.cli.main import main
    from deepmotion.simulator.crowd import CROWD_MODELS

    rows = _walk(1, (0.0, 5.0), (0.5, 0.0), 21) + _walk(2, (10.0, 5.1), (-0.5, 0.0), 21)
    scene = _empty_scene(tmp_path, rows, "meet")
    folder = str(tmp_path / "meet")
    assert main(["crowd", "calibrate", folder, "--model", "power_law", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["crowd"]["model"] == "power_law"
    assert printed["crowd"]["power_law"]["k_m2"] == CROWD_MODELS["power_law"].power_law.k_m2
    assert printed["scenes"][0]["contacts_per_person"] == 0.0
    monkeypatch.setattr("deepmotion.simulator.calibrate.POWER_LAW_GRID", {"k_m2": (0.0, 0.5)})
    out = tmp_path / "tune.json"
    assert main(["crowd", "tune", folder, "--model", "power_law", "--out", str(out)]) == 0
    saved = json.loads(out.read_text())
    assert saved["model"] == "power_law" and saved["grid"] == {"k_m2": [0.0, 0.5]}
    by_k = {t["params"]["k_m2"]: t for t in saved["trials"]}
    # k = 0 and no distance repulsion (the tuned crowd's A = 0): the two walk into each other
    # (as the recorded two do); with the time-to-collision term they make way.
    contacts = {k: t["scenes"][0]["contacts_per_person"] for k, t in by_k.items()}
    assert contacts[0.0] > 0.0 == contacts[0.5]
    assert scene.name == "meet"


# The head-on sidestep the tune scored best of its settings above 0 (docs/crowd.md); the tuned
# power law itself keeps 0, the tune's winner by 0.004 m.
HEAD_ON = 0.5


@pytest.mark.slow
def test_the_power_law_with_a_head_on_sidestep_walks_around_a_robot_in_its_way(
    tmp_path: Path,
) -> None:
    from deepmotion.simulator.calibrate import with_params
    from deepmotion.simulator.crowd import CROWD_MODELS
    from tests.simulator.test_crowd import _corridor, standing_robot_path

    scene = _corridor(tmp_path)  # a person walks along y = 5 through a robot standing there
    config = SimConfig(max_steps=60, crowd="power_law")
    stepping = with_params(CROWD_MODELS["power_law"], head_on_sidestep=HEAD_ON)
    batch = ReplayBatch(scene, [9], config, crowd_model=stepping)
    path, record = standing_robot_path(batch)
    assert record.contacts == 0 and record.close_contacts == 0 and record.min_gap_m > 0.0
    assert path[:, 0].max() > 16.0  # past the robot
    assert path[:, 1].min() < 5.0 - 0.3  # stepped to their right (-y when walking +x)
    assert 3.0 < path[:, 1].min() and path[:, 1].max() < 7.0  # between the walls
    assert batch.crowd is not None and batch.crowd.reached[0, 0]
    assert record.disturbance.extra_path_m > 0.05  # the detour it cost them
    # The tuned power law (no sidestep) only brakes and walks into the robot.
    _, record = standing_robot_path(ReplayBatch(scene, [9], config))
    assert record.contacts == 1


def test_an_exact_head_on_pair_passes_in_the_power_law_crowd_with_a_sidestep(
    tmp_path: Path,
) -> None:
    from deepmotion.simulator.calibrate import with_params
    from deepmotion.simulator.crowd import CROWD_MODELS

    rows = _walk(1, (0.0, 5.0), (0.5, 0.0), 21) + _walk(2, (10.0, 5.0), (-0.5, 0.0), 21)
    scene = _empty_scene(tmp_path, rows)
    touching = CrowdConfig().forces.person_d_m

    def closest(config: CrowdConfig) -> tuple[float, np.ndarray, object]:
        crowd, xy = _run_crowd(scene, 60, config)
        gap = np.linalg.norm(xy[:, 0] - xy[:, 1], axis=-1)
        assert np.isfinite(gap).sum() > 10
        return float(np.nanmin(gap)), xy, crowd

    tuned = CROWD_MODELS["power_law"]
    gap, xy, crowd = closest(with_params(tuned, head_on_sidestep=HEAD_ON))
    assert gap > touching  # never touched
    assert crowd.reached[0].all()  # both at their goals, on the far side
    # Each stepped to their own right: person 1 (walking +x) below the line, person 2 above.
    assert np.nanmin(xy[:, 0, 1]) < 5.0 - 0.1 and np.nanmax(xy[:, 1, 1]) > 5.0 + 0.1
    assert closest(tuned)[0] < touching  # without it they walk into each other
