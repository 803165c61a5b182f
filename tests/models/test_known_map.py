"""The known map (deepmotion.models.known_map): the network reads its scans with the static map's
returns taken out; the people (also in front of a wall) are kept; a scene without a map, or the
setting off, changes nothing; the decision setting reaches the policy through load_policy."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import torch

from deepmotion.models.checkpoint import load_policy, save_checkpoint
from deepmotion.models.known_map import KnownMapPolicy, people_only_scans
from deepmotion.models.registry import build_model
from deepmotion.simulator import ReplayBatch, SimConfig
from deepmotion.simulator.encoding import N_BINS
from deepmotion.simulator.lidar import LidarConfig, beam_directions, scan_batch, scene_walls
from deepmotion.simulator.policy import Action, Observation
from tests.models.tiny import TINY
from tests.simulator.test_route import START, _scene, walled_scene


class _Recorder:
    """Heads for its goal at 1 m/s and keeps the scans it was given."""

    name = "recorder"

    def __init__(self) -> None:
        self.scans: list[np.ndarray] = []

    def reset(self, n_episodes: int) -> None:
        self.scans = []

    def act(self, observation: Observation) -> Action:
        self.scans.append(observation.state[:, 1, :N_BINS].copy())
        bins = np.argmax(observation.state[:, 1, N_BINS : 2 * N_BINS], axis=1)
        return Action(heading_deg=bins + 0.5, speed_mps=np.ones(len(bins)))


def _first_observation(scene, people=(1,)) -> Observation:
    return ReplayBatch(scene, list(people), SimConfig()).reset()


def test_the_walls_returns_are_taken_out_and_nothing_else(tmp_path: Path) -> None:
    obs = _first_observation(walled_scene(tmp_path))  # the wall at y = 5 m, x >= 5 m
    full = obs.state[0, 1, :N_BINS]
    kept = people_only_scans(obs)[0]
    removed = kept != full
    assert removed.sum() > 10  # the wall fills tens of beams from (8, 3)
    np.testing.assert_array_equal(kept[removed], obs.lidar_range_m)
    # the beams taken out point at the wall: up from START, hitting y = 5 m at their range
    hit_y = START[1] + full[removed] * beam_directions(N_BINS)[removed, 1]
    np.testing.assert_allclose(hit_y, 5.0, atol=0.15)
    # every other beam is as it was (person 2's returns among them, if it is in view)
    np.testing.assert_array_equal(kept[~removed], full[~removed])


def test_a_person_in_front_of_the_wall_is_kept(tmp_path: Path) -> None:
    scene = walled_scene(tmp_path)
    obs = _first_observation(scene)
    up = 90  # the beam straight up from START hits the wall 2 m away
    assert abs(obs.state[0, 1, up] - 2.0) < 0.15
    # put a person 1 m above the robot, in front of the wall: its return stays
    people = np.array([[[START[0], START[1] + 1.0]]])
    scan = scan_batch(
        scene_walls(scene), np.array([START]), people, np.ones((1, 1), bool), LidarConfig()
    )
    state = obs.state.copy()
    state[0, 1, :N_BINS] = scan[0]
    kept = people_only_scans(dataclasses.replace(obs, state=state))[0]
    assert abs(kept[up] - 0.8) < 1e-4  # the person's near side, not the wall, not "nothing"
    assert kept[60] == obs.lidar_range_m  # a wall beam beside it is taken out


def test_a_scene_without_a_map_is_unchanged(tmp_path: Path) -> None:
    scene = _scene(tmp_path, "open", None)
    obs = _first_observation(scene, people=(1, 2))
    np.testing.assert_array_equal(people_only_scans(obs), obs.state[:, 1, :N_BINS])
    inner = _Recorder()
    policy = KnownMapPolicy(inner)
    policy.reset(2)
    policy.act(obs)
    np.testing.assert_array_equal(inner.scans[0], obs.state[:, 1, :N_BINS])


def test_in_closed_loop_the_network_is_given_scans_without_the_wall(tmp_path: Path) -> None:
    scene = walled_scene(tmp_path)
    inner = _Recorder()
    policy = KnownMapPolicy(inner)
    batch = ReplayBatch(scene, [1], SimConfig(max_steps=10))
    policy.reset(1)
    obs = batch.reset()
    full_scans = []
    while not batch.done:
        full_scans.append(obs.state[:, 1, :N_BINS].copy())
        obs = batch.step(policy.act(obs))
    given, full = np.concatenate(inner.scans), np.concatenate(full_scans)
    assert (given >= full).all()  # only ever farther: returns taken out, none added
    assert (given > full).sum(axis=1).min() > 10  # the wall is in view at every step


def _plus_checkpoint(tmp_path: Path, **decision) -> Path:
    torch.manual_seed(0)
    config = dataclasses.replace(TINY["deepmotion_plus"], **decision)
    model = build_model("deepmotion_plus", config).eval()
    with torch.no_grad():  # a heading that reads the scan, at a walking speed
        torch.nn.init.normal_(model.direction_head.weight, std=1.0)
        model.speed_head.bias.fill_(1.0)
    return save_checkpoint(tmp_path / f"plus{len(decision)}.pt", model, config)


def test_load_policy_wraps_the_network_only_with_known_map(tmp_path: Path) -> None:
    path = _plus_checkpoint(tmp_path)
    plain = load_policy(path, detour=False)
    assert not isinstance(plain, KnownMapPolicy)
    mapped = load_policy(path, detour=False, decision={"known_map": True})
    assert isinstance(mapped, KnownMapPolicy)
    detoured = load_policy(path, decision={"known_map": True})
    assert isinstance(detoured.policy, KnownMapPolicy)  # inside the detour, which sees walls
    # a checkpoint trained with it on carries it
    carried = load_policy(_plus_checkpoint(tmp_path, known_map=True), detour=False)
    assert isinstance(carried, KnownMapPolicy)


def test_evaluate_drives_the_checkpoint_with_its_decision_changed(tmp_path: Path) -> None:
    from deepmotion.cli.main import main

    scene_dir = tmp_path / "walled"
    walled_scene(tmp_path)  # writes tmp_path / "walled"
    path = _plus_checkpoint(tmp_path)
    common = ["evaluate", "--checkpoint", str(path), "--data", str(scene_dir), "--split", "all"]
    common += ["--max-steps", "20", "--no-figures", "--no-detour"]
    outs = {}
    for tag, extra in (("plain", []), ("mapped", ["--plus-setting", "known_map=true"])):
        outs[tag] = tmp_path / tag
        assert main([*common, *extra, "--out", str(outs[tag])]) == 0
    plain = json.loads((outs["plain"] / "results.json").read_text())
    mapped = json.loads((outs["mapped"] / "results.json").read_text())
    assert "plus_decision" not in plain["config"]
    assert mapped["config"]["plus_decision"] == {"known_map": True}
    # the network read other scans (the wall taken out), so it walked other paths
    paths = [json.loads((outs[t] / "episodes.json").read_text()) for t in ("plain", "mapped")]
    assert [e["dtw"] for e in paths[0]["deepmotion_plus@nodetour"]] != [
        e["dtw"] for e in paths[1]["deepmotion_plus@nodetour"]
    ]


def test_evaluate_refuses_a_setting_that_is_not_a_decision(tmp_path: Path, capsys) -> None:
    from deepmotion.cli.main import main

    path = _plus_checkpoint(tmp_path)
    argv = ["evaluate", "--checkpoint", str(path), "--out", str(tmp_path / "o")]
    assert main([*argv, "--plus-setting", "trunk_channels=8"]) == 1
    assert "trunk_channels=8" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_evaluate_refuses_decision_settings_without_a_plus_checkpoint(
    tmp_path: Path, capsys
) -> None:
    from deepmotion.cli.main import main

    torch.manual_seed(0)
    grp = build_model("grp", TINY["grp"]).eval()
    path = save_checkpoint(tmp_path / "grp.pt", grp, TINY["grp"])
    walled_scene(tmp_path)
    argv = ["evaluate", "--checkpoint", str(path), "--data", str(tmp_path / "walled")]
    argv += ["--split", "all", "--out", str(tmp_path / "o"), "--plus-setting", "known_map=true"]
    assert main(argv) == 1
    assert "give a deepmotion_plus --checkpoint" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
