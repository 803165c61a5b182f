"""``deepmotion bench env``: the vector env's figures against single envs (no speed asserted)."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("gymnasium")

from deepmotion.benchmarks.vector_env import bench_vector_env
from deepmotion.cli.main import main
from deepmotion.simulator.config import SimConfig


def test_bench_vector_env_reports_both_crowds(synthetic_scene) -> None:
    rows = []
    r = bench_vector_env(
        synthetic_scene,
        sizes=(1, 3),
        steps=2,
        repeats=2,
        single_envs=2,
        warmup_steps=1,
        sim=SimConfig(lidar_range_m=8.0),
        on_row=rows.append,
    )
    assert set(r["modes"]) == {"replay", "reactive"} and len(rows) == 4
    for mode in r["modes"].values():
        assert mode["single_env_steps_per_s"] > 0 and mode["single_envs"] == 2
        assert [v["num_envs"] for v in mode["vector"]] == [1, 3]
        for v in mode["vector"]:
            assert v["env_steps_per_s"] > 0 and v["ratio_to_single"] > 0
            assert len(v["times_s"]) == 2


def test_bench_env_command_writes_json(synthetic_dir, tmp_path, capsys) -> None:
    out = tmp_path / "env.json"
    argv = ["bench", "env", "--data", str(synthetic_dir), "--num-envs", "2", "--crowd", "replay"]
    argv += ["--steps", "2", "--repeats", "1", "--single-envs", "2", "--range-m", "8"]
    argv += ["--warmup-steps", "1"]
    assert main([*argv, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "vector N=2" in printed and "single env" in printed
    saved = json.loads(out.read_text())["env"]
    assert saved["modes"]["replay"]["vector"][0]["num_envs"] == 2
    assert main(["bench", "env", "--num-envs", "0", "--data", str(synthetic_dir)]) != 0


def test_bench_env_takes_the_fast_caster_into_both_envs(
    synthetic_dir, tmp_path, monkeypatch
) -> None:
    from deepmotion.envs import CrowdReplayEnv, CrowdReplayVectorEnv

    made: list[str] = []
    for cls in (CrowdReplayEnv, CrowdReplayVectorEnv):
        original = cls.__init__

        def spy(self, *args, _original=original, **kwargs):
            made.append(kwargs.get("lidar_caster", "exact"))
            _original(self, *args, **kwargs)

        monkeypatch.setattr(cls, "__init__", spy)
    out = tmp_path / "env.json"
    argv = ["bench", "env", "--data", str(synthetic_dir), "--num-envs", "2", "--crowd", "replay"]
    argv += ["--steps", "1", "--repeats", "1", "--single-envs", "1", "--warmup-steps", "0"]
    assert main([*argv, "--caster", "fast", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["env"]["lidar_caster"] == "fast"
    assert made and set(made) == {"fast"}  # the single envs, the vector env and its own
