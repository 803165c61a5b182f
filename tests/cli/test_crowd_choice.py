"""``--crowd power_law`` wherever a crowd is chosen: evaluate (results.json records the model),
render, sweep, reproduce (a table per crowd), crowd calibrate, and the Gymnasium environment."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from deepmotion.cli.main import build_parser, main
from deepmotion.cli.sim_options import sim_config
from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.results import load_results
from deepmotion.pipeline.reproduce import ReproduceConfig
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.crowd import CROWD_MODELS, crowd_parameters
from tests.pipeline.test_sweep_crowd import _cell

POWER_LAW = dataclasses.asdict(CROWD_MODELS["power_law"])
# What results.json records of it (the options that are off left out).
POWER_LAW_RECORD = crowd_parameters(CROWD_MODELS["power_law"])


def test_evaluate_render_and_sweep_take_the_power_law_crowd() -> None:
    commands = {
        "evaluate": ["evaluate", "--method", "sfm", "--out", "x"],
        "render": ["render", "--method", "sfm", "--person", "1", "--out", "x.gif"],
        "sweep": ["sweep", "--methods", "sfm", "--seeds", "0", "--out", "x"],
    }
    for argv in commands.values():
        args = build_parser(argv).parse_args([*argv, "--crowd", "power_law"])
        assert args.crowd == "power_law"
    evaluate = commands["evaluate"]
    args = build_parser(evaluate).parse_args([*evaluate, "--crowd", "power_law"])
    assert sim_config(args) == SimConfig(crowd="power_law")


def _evaluate(synthetic_dir: Path, out: Path, crowd: str) -> tuple[dict, list]:
    args = ["evaluate", "--method", "sfm", "--data", str(synthetic_dir), "--out", str(out)]
    assert main([*args, "--crowd", crowd, "--no-figures", "--test-people", "6"]) == 0
    episodes = json.loads((out / "episodes.json").read_text())["sfm"]
    return load_results(out / "results.json"), episodes


@pytest.mark.slow
def test_evaluate_in_the_power_law_crowd_records_its_model(
    synthetic_dir: Path, tmp_path: Path
) -> None:
    results, episodes = _evaluate(synthetic_dir, tmp_path / "pl", "power_law")
    assert results["config"]["sim"]["crowd"] == "power_law"
    assert results["config"]["crowd_model"] == POWER_LAW_RECORD
    assert results["config"]["crowd_model"]["model"] == "power_law"
    assert "crowd_models" not in results["config"] and "orca_model" not in results["config"]
    entry = results["methods"]["sfm"]
    assert entry["disturbance"] is not None and entry["disturbance"]["n"] == entry["n"]
    # The choice reaches the crowd: the same robot meets other people than in the social
    # force crowd.
    social, social_episodes = _evaluate(synthetic_dir, tmp_path / "sf", "reactive")
    assert social["config"]["crowd_model"]["model"] == "social_force"
    assert [e["person_id"] for e in social_episodes] == [e["person_id"] for e in episodes]
    assert [e["disturbance"] for e in social_episodes] != [e["disturbance"] for e in episodes]


@pytest.mark.slow
def test_render_and_sweep_in_the_power_law_crowd(
    synthetic_dir: Path, synthetic_scene: Scene, tmp_path: Path, capsys
) -> None:
    person = synthetic_scene.usable_people[0]
    out = tmp_path / "pl.gif"
    argv = ["render", "--method", "sfm", "--data", str(synthetic_dir), "--crowd", "power_law"]
    assert main([*argv, "--person", str(person), "--out", str(out), "--max-steps", "12"]) == 0
    assert "people near it walked" in capsys.readouterr().out and out.stat().st_size > 1000
    cell = _cell(synthetic_dir, tmp_path / "sweep", "--crowd", "power_law")
    assert cell["settings"]["sim"]["crowd"] == "power_law"
    assert cell["summary"]["disturbance"] is not None


@pytest.mark.slow
def test_reproduce_gives_a_table_per_crowd(synthetic_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "reproduce"
    args = ["reproduce", "--data", str(synthetic_dir), "--out", str(out), "--quick"]
    args += ["--networks", "emp", "--test-people", "3", "--max-steps", "15", "--no-progress"]
    crowds = ["orca", "power_law", "replay", "reactive"]  # tabled in CROWD_MODES order
    assert main([*args, "--jobs", "1", "--crowd", *crowds]) == 0
    results = load_results(out / "results.json")
    config = results["config"]
    assert config["reproduce"]["crowds"] == ["replay", "reactive", "power_law", "orca"]
    assert config["sim"]["crowd"] == "replay"
    assert set(config["crowd_models"]) == {"reactive", "power_law", "orca"}
    assert config["crowd_models"]["power_law"] == POWER_LAW_RECORD
    rows = list(results["methods"])
    assert "emp" in rows and "human_replay" in rows and "emp@blind" in rows
    assert all(results["methods"][k]["disturbance"] is None for k in rows)
    md = (out / "results.md").read_text()
    for crowd, title in [
        ("reactive", "## In a reactive crowd"),
        ("power_law", "## In the power-law crowd"),
        ("orca", "## In the ORCA crowd"),
    ]:
        table = results[crowd]
        assert table["sim"]["crowd"] == crowd
        assert list(table["methods"]) == rows, crowd
        for key, entry in table["methods"].items():
            assert entry["n"] == results["methods"][key]["n"] == 3, (crowd, key)
            assert entry["disturbance"]["n"] == 3, (crowd, key)
        episodes = json.loads((out / f"episodes_{crowd}.json").read_text())
        assert set(episodes) == set(rows)
        assert title in md
    # The crowds differ: the tables are not copies of one another.
    cost = {c: [results[c]["methods"][k]["disturbance"] for k in rows] for c in crowds[:2]}
    assert cost["orca"] != cost["power_law"]


def test_reproduce_config_orders_the_crowds_and_refuses_a_repeat() -> None:
    config = ReproduceConfig(crowds=("power_law", "replay", "orca"))
    assert config.crowds == ("replay", "power_law", "orca")
    assert config.sim().crowd == "replay" and config.sim("power_law").crowd == "power_law"
    with pytest.raises(DeepMotionError, match="each once"):
        ReproduceConfig(crowds=("reactive", "reactive"))
    with pytest.raises(DeepMotionError, match="one or more of"):
        ReproduceConfig(crowds=("ghosts",))


def test_crowd_calibrate_takes_the_power_law_crowd(tmp_path: Path, capsys) -> None:
    from tests.cli.test_crowd_cli import _parallel_walkers

    _parallel_walkers(tmp_path)
    scene_dir = str(tmp_path / "walkers")
    assert main(["crowd", "calibrate", scene_dir, "--crowd", "power_law", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["mode"] == "power_law" and printed["crowd"] == POWER_LAW
    assert main(["crowd", "calibrate", scene_dir, "--model", "power_law", "--json"]) == 0
    same = json.loads(capsys.readouterr().out)
    assert same["scenes"] == printed["scenes"]  # the same crowd, chosen either way
    assert (
        main(["crowd", "calibrate", scene_dir, "--crowd", "power_law", "--model", "social_force"])
        == 1
    )
    assert "power-law parameters" in capsys.readouterr().err


def test_the_gymnasium_environment_takes_the_power_law_crowd(synthetic_scene: Scene) -> None:
    pytest.importorskip("gymnasium")
    from deepmotion.envs import CrowdReplayEnv

    env = CrowdReplayEnv(synthetic_scene, crowd="power_law", render_mode="rgb_array")
    assert env.config.crowd == "power_law"
    obs, _info = env.reset(seed=1)
    assert env.batch.crowd is not None and env.batch.crowd_model == CROWD_MODELS["power_law"]
    for _ in range(3):
        obs, _reward, terminated, truncated, _info = env.step(np.array([0.0, 1.0], np.float32))
        if terminated or truncated:
            break
    assert env.observation_space.contains(obs)
    assert env.render().ndim == 3


def test_the_vector_environment_takes_the_power_law_crowd(synthetic_scene: Scene) -> None:
    pytest.importorskip("gymnasium")
    from tests.envs.test_vector_env import SHORT, _run_both

    # Every slot of the vector env steps as a single env in the power-law crowd would.
    ends, _staggered, cohorts = _run_both(
        synthetic_scene, n=3, steps=40, seed=4, config=SHORT, crowd="power_law"
    )
    assert ends >= 2 and cohorts >= 2


def test_bench_env_takes_the_power_law_crowd(synthetic_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "env.json"
    argv = ["bench", "env", "--data", str(synthetic_dir), "--num-envs", "2"]
    argv += ["--crowd", "power_law", "--steps", "2", "--repeats", "1", "--single-envs", "2"]
    assert main([*argv, "--range-m", "8", "--warmup-steps", "1", "--out", str(out)]) == 0
    modes = json.loads(out.read_text())["env"]["modes"]
    assert list(modes) == ["power_law"] and modes["power_law"]["vector"][0]["num_envs"] == 2
