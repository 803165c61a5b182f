"""``deepmotion render``: a readable GIF with one frame per simulator state."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageSequence

from deepmotion.cli.main import main
from deepmotion.errors import DeepMotionError
from deepmotion.report.render import render_episode
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.policy import Action, Observation


class _Still:
    name = "still"

    def reset(self, n_episodes: int) -> None:
        pass

    def act(self, observation: Observation) -> Action:
        n = len(observation.robot_xy_m)
        return Action(np.zeros(n), np.zeros(n))


def _frames(path):
    with Image.open(path) as gif:
        assert gif.format == "GIF"
        return [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(gif)]


@pytest.mark.slow
def test_cli_render_baseline_writes_steps_plus_one_frames(
    synthetic_dir, synthetic_scene, tmp_path, capsys
):
    person = synthetic_scene.people[0]
    out = tmp_path / "figs" / "episode.gif"
    argv = ["render", "--method", "straight_line", "--data", str(synthetic_dir)]
    assert main([*argv, "--person", str(person), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    steps = int(printed.split(" after ")[1].split(" steps")[0])
    frames = _frames(out)
    assert len(frames) == steps + 1 and steps > 3
    assert frames[0].shape[2] == 3 and not np.array_equal(frames[0], frames[-1])
    assert f"{steps + 1} frames" in printed
    assert sorted(p.name for p in out.parent.iterdir()) == ["episode.gif"]  # no temp left


@pytest.mark.slow
def test_render_episode_timeout_frame_count(synthetic_scene, tmp_path):
    config = SimConfig(max_steps=6)
    record, n_frames = render_episode(
        _Still(), synthetic_scene, synthetic_scene.people[1], tmp_path / "still.gif", config=config
    )
    assert record.end == "timeout" and record.steps == 6 and n_frames == 7
    assert len(_frames(tmp_path / "still.gif")) == 7  # frames differ by their step label


def test_render_errors(synthetic_dir, tmp_path, capsys):
    with pytest.raises(DeepMotionError, match=r"\.gif"):
        render_episode(_Still(), None, 1, tmp_path / "x.mp4")
    base = [
        "render",
        "--data",
        str(synthetic_dir),
        "--person",
        "1",
        "--out",
        str(tmp_path / "a.gif"),
    ]
    assert main([*base, "--method", "grp"]) == 1
    assert "--checkpoint" in capsys.readouterr().err
    assert main([*base, "--method", "straight_line", "--scene", "nope"]) == 1
    assert "no scene named 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "a.gif").exists()


@pytest.mark.slow
def test_cli_render_checkpoint(synthetic_dir, synthetic_scene, tmp_path, capsys):
    pytest.importorskip("torch")
    from deepmotion.models.checkpoint import save_checkpoint
    from tests.export.test_onnx import small_model
    from tests.models.tiny import TINY

    ckpt = save_checkpoint(
        tmp_path / "lstm.pt", small_model("deepmotion_lstm"), TINY["deepmotion_lstm"]
    )
    out = tmp_path / "lstm.gif"
    argv = ["render", "--checkpoint", str(ckpt), "--data", str(synthetic_dir), "--max-steps", "5"]
    assert main([*argv, "--person", str(synthetic_scene.people[2]), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    steps = int(printed.split(" after ")[1].split(" steps")[0])
    assert "deepmotion_lstm" in printed and 1 <= steps <= 5
    assert len(_frames(out)) == steps + 1


@pytest.mark.parametrize("fps", ["1e-9", "0.05", "1000", "51", "0", "-2", "nan", "inf"])
def test_cli_render_fps_outside_its_range_is_one_error_before_the_work(
    synthetic_dir, synthetic_scene, tmp_path, capsys, monkeypatch, fps
):
    ran = []
    monkeypatch.setattr("deepmotion.report.render.render_episode", lambda *a, **k: ran.append(1))
    out = tmp_path / "episode.gif"
    argv = ["render", "--method", "straight_line", "--data", str(synthetic_dir), "--person"]
    argv += [str(synthetic_scene.people[0]), "--out", str(out), "--fps", fps]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert "--fps" in err and "0.1" in err and "50" in err, err
    assert not ran and not out.exists()


def test_render_episode_refuses_an_fps_outside_its_range(synthetic_scene, tmp_path):
    with pytest.raises(DeepMotionError, match="fps"):
        render_episode(
            _Still(), synthetic_scene, synthetic_scene.people[0], tmp_path / "a.gif", fps=1e-9
        )
    assert not (tmp_path / "a.gif").exists()


@pytest.mark.slow
def test_render_at_the_ends_of_the_fps_range(synthetic_dir, synthetic_scene, tmp_path):
    argv = ["render", "--method", "straight_line", "--data", str(synthetic_dir), "--person"]
    argv += [str(synthetic_scene.people[0]), "--max-steps", "2"]
    for fps, ms in (("0.1", 10_000), ("50", 20)):
        out = tmp_path / f"at{fps}.gif"
        assert main([*argv, "--out", str(out), "--fps", fps]) == 0
        with Image.open(out) as gif:
            assert gif.info["duration"] == ms
