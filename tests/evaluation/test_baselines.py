"""Baselines and the runner on the synthetic scene (no real data needed)."""

from __future__ import annotations

import numpy as np
import pytest

from deepmotion.data.scene import Scene, load_scene
from deepmotion.data.split import split_people
from deepmotion.data.synthetic import write_synthetic_scene
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.baselines import (
    HumanReplay,
    SocialForcePolicy,
    TrackFollowerPolicy,
    make_baseline,
)
from deepmotion.evaluation.metrics import dtw, spd
from deepmotion.evaluation.runner import evaluate_policy, run_episodes
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.recorded import recorded_episodes
from deepmotion.simulator.replay import ReplayBatch


def people(scene: Scene) -> list[int]:
    return scene.usable_people


def independent_contacts(scene: Scene, pid: int, radius_sum_m: float = 0.4) -> int:
    """Contacts the recorded person had, counted with a plain loop over frames."""
    track = scene.track(pid)
    events, before = 0, set()
    for frame, xy in zip(track.frames, track.xy_m, strict=True):
        ids, others = scene.positions_at(int(frame))
        now = {
            int(i)
            for i, o in zip(ids, others, strict=True)
            if i != pid and np.linalg.norm(o - xy) <= radius_sum_m
        }
        events += len(now - before)
        before = now
    return events


@pytest.mark.slow
def test_human_replay_is_exact_and_has_the_recorded_contacts(synthetic_scene: Scene) -> None:
    ids = people(synthetic_scene)
    records = HumanReplay().episodes(synthetic_scene, ids, SimConfig())
    assert len(records) == len(ids)
    for r in records:
        assert spd(r.path_xy_m, r.human_xy_m) == 0.0
        assert dtw(r.path_xy_m, r.human_xy_m) == 0.0
        assert r.contacts == independent_contacts(synthetic_scene, r.person_id)
        assert r.end == "goal"
    assert sum(r.contacts for r in records) > 0  # the streams do touch: the check has teeth


@pytest.mark.slow
def test_human_replay_agrees_with_the_simulator_driven_by_the_track(synthetic_scene: Scene) -> None:
    """Stepping ReplayBatch towards each next recorded point reproduces the same contacts."""
    ids = people(synthetic_scene)
    config = SimConfig(goal_tolerance_m=0.0)
    batch = ReplayBatch(synthetic_scene, ids, config)
    policy = TrackFollowerPolicy()
    obs = batch.reset()
    for _ in range(max(len(synthetic_scene.track(p)) for p in ids) - 1):
        obs = batch.step(policy.act(obs))
        if batch.done:
            break
    simulated = {r.person_id: r.contacts for r in batch.records()}
    replayed = {r.person_id: r.contacts for r in recorded_episodes(synthetic_scene, ids, config)}
    assert simulated == replayed


def head_on_scene(tmp_path) -> Scene:
    """Person 1 walks +x, person 2 walks -x 5 cm beside it, slowly: they overlap for a few frames."""
    folder = tmp_path / "headon"
    write_synthetic_scene(folder, seed=0)
    rows = []
    for t in range(81):
        frame = t * 10
        rows.append((frame, 1, 2.0 + 0.1 * t, 3.0))
        rows.append((frame, 2, 10.0 - 0.1 * t, 3.05))
    text = "".join(f"{f} {p} {x} 0 {y} 0 0 0\n" for f, p, x, y in rows)
    (folder / "obsmat.txt").write_text(text)
    # Clear the pillar so nothing blocks the corridor's centre line.
    from PIL import Image

    img = np.array(Image.open(folder / "map.png"))
    h = img.shape[0]
    img[h // 4 : 3 * h // 4, :] = 0
    Image.fromarray(img).save(folder / "map.png")
    return load_scene(folder)


@pytest.mark.slow
def test_head_on_pass_is_one_collision_not_one_per_step(tmp_path) -> None:
    scene = head_on_scene(tmp_path)
    (r,) = recorded_episodes(scene, [1])
    touching_steps = int(np.sum(np.array(r.gaps_m) <= 0))
    assert touching_steps >= 2  # the overlap lasts several steps...
    assert r.contacts == 1  # ...and counts once
    assert r.min_gap_m == 0.0
    # The same through the simulator: a straight walker on the recorded line.
    (sim,) = run_episodes(make_baseline("straight_line", train_speed_mps=0.25), scene, [1])
    assert sim.contacts == 1


@pytest.mark.slow
def test_straight_line_reaches_goal_on_a_straight_track(tmp_path) -> None:
    scene = head_on_scene(tmp_path)
    (r,) = run_episodes(make_baseline("straight_line_oracle"), scene, [1])
    assert r.end == "goal"
    assert scene.person_speed_mps(1) == pytest.approx(0.25)
    # Same speed, same line: the robot follows the person exactly until the goal tolerance.
    assert np.allclose(r.path_xy_m, scene.track(1).xy_m[: len(r.path_xy_m)])


@pytest.mark.slow
def test_sfm_swerves_around_an_oncoming_person(tmp_path) -> None:
    scene = head_on_scene(tmp_path)
    (sfm,) = run_episodes(SocialForcePolicy(), scene, [1])
    (line,) = run_episodes(make_baseline("straight_line_oracle"), scene, [1])
    assert sfm.end == "goal"
    assert line.contacts == 1
    assert sfm.min_gap_m > line.min_gap_m
    assert np.abs(sfm.path_xy_m[:, 1] - 3.0).max() > 0.1  # it left the straight line


def test_sfm_force_closed_form() -> None:
    policy = SocialForcePolicy()
    c = policy.config
    xy = np.array([[0.0, 0.0]])
    vel = np.array([[1.0, 0.0]])
    goal = np.array([[10.0, 0.0]])
    v0 = np.array([1.0])
    # A person 1 m straight ahead (phi = 0, w = 1): pushes back along -x.
    person = np.array([[[1.0, 0.0]]])
    f = policy.force(xy, vel, goal, v0, person, np.array([[True]]), None)
    expected = -c.person_a_mps2 * np.exp((c.person_d_m - 1.0) / c.person_b_m)
    assert f[0] == pytest.approx([expected, 0.0])
    # Behind the robot (phi = pi): weight lambda.
    f_behind = policy.force(xy, vel, goal, v0, -person, np.array([[True]]), None)
    assert f_behind[0, 0] == pytest.approx(-expected * c.anisotropy_lambda)
    # Absent people exert nothing; at v = v0 e_goal the goal term vanishes.
    f_none = policy.force(xy, vel, goal, v0, person, np.array([[False]]), None)
    assert f_none[0] == pytest.approx([0.0, 0.0])


@pytest.mark.slow
def test_evaluate_policy_on_a_split(synthetic_scene: Scene) -> None:
    split = split_people([synthetic_scene], seed=0)
    ev = evaluate_policy(make_baseline("sfm"), [synthetic_scene], split, seed=1)
    assert ev.summary["n"] == len(split.test) == len(ev.records)
    assert 0.0 <= ev.summary["target"] <= 1.0
    assert ev.summary["spd"] > 0
    again = evaluate_policy(make_baseline("sfm"), [synthetic_scene], split, seed=1)
    assert again.summary["ci95"] == ev.summary["ci95"]
    assert again.summary["spd"] == ev.summary["spd"]


def test_unknown_baseline_and_missing_speed_are_clear_errors() -> None:
    with pytest.raises(DeepMotionError, match="expected one of"):
        make_baseline("astar")
    with pytest.raises(DeepMotionError, match="mean speed"):
        make_baseline("straight_line")
