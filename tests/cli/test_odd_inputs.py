"""Odd inputs get a one-line error that says what they are: devices, FIFOs and links to them
("exists but is not a regular file", not "not found"), a text file given as a checkpoint, a
crowd where nobody moves, an ONNX file whose method is no name, a Gym action of -inf or NaN;
and a train --split that fails leaves no half-made run folder."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from deepmotion.cli.main import main
from deepmotion.errors import DeepMotionError

NOT_REGULAR = "exists but is not a regular file"
WALK = "0 1 0 0\n10 1 1 0\n20 1 2 0\n0 2 5 5\n10 2 5 6\n20 2 5 7\n"


def _one_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("deepmotion: error: "), err
    return err


@pytest.fixture
def odd_paths(tmp_path: Path) -> dict[str, Path]:
    fifo = tmp_path / "fifo.txt"
    os.mkfifo(fifo)
    link = tmp_path / "zero.txt"
    link.symlink_to("/dev/zero")
    return {"device": Path("/dev/zero"), "fifo": fifo, "link": link}


@pytest.mark.parametrize("kind", ["device", "fifo", "link"])
def test_data_that_is_not_a_regular_file_says_so(odd_paths, kind: str, capsys) -> None:
    path = odd_paths[kind]
    assert main(["data", "check", str(path)]) == 1
    err = _one_error(capsys)
    assert f"{path}: {NOT_REGULAR}" in err and "not found" not in err


@pytest.mark.parametrize("name", ["obsmat.txt", "H.txt", "map.png"])
def test_a_scene_file_that_is_a_fifo_or_device_says_so(tmp_path: Path, name: str, capsys) -> None:
    folder = tmp_path / "scene"
    folder.mkdir()
    (folder / "obsmat.txt").write_text("0 1 0 0 0 0 0 0\n10 1 1 0 0 0 0 0\n")
    (folder / "H.txt").write_text("1 0 0\n0 1 0\n0 0 1\n")
    (folder / name).unlink(missing_ok=True)
    if name == "H.txt":
        (folder / name).symlink_to("/dev/zero")
    else:
        os.mkfifo(folder / name)
    assert main(["data", "check", str(folder)]) == 1
    err = _one_error(capsys)
    assert f"{folder / name}: {NOT_REGULAR}" in err


def test_a_checkpoint_that_is_a_device_or_text_says_what_it_is(tmp_path, synthetic_dir, capsys):
    text = tmp_path / "notes.txt"
    text.write_text("hello\nthis is no checkpoint\n")
    base = ["evaluate", "--data", str(synthetic_dir), "--out", str(tmp_path / "out")]
    assert main([*base, "--checkpoint", "/dev/zero"]) == 1
    assert f"/dev/zero: {NOT_REGULAR}" in _one_error(capsys)
    assert main([*base, "--checkpoint", str(text)]) == 1
    assert (
        f"{text}: not a deepmotion checkpoint (expected a file saved by deepmotion train)"
        in _one_error(capsys)
    )
    assert not (tmp_path / "out").exists()


def test_an_onnx_path_that_is_a_device_says_so(tmp_path, synthetic_dir, capsys) -> None:
    pytest.importorskip("onnx")
    link = tmp_path / "model.onnx"
    link.symlink_to("/dev/null")
    argv = ["evaluate", "--onnx", str(link), "--data", str(synthetic_dir)]
    assert main([*argv, "--out", str(tmp_path / "out")]) == 1
    assert f"{link}: {NOT_REGULAR}" in _one_error(capsys)


@pytest.mark.parametrize("method", ["sfm", "straight_line", "dwa"])
def test_a_crowd_where_nobody_moves_is_refused_at_the_start(tmp_path, method, capsys) -> None:
    still = tmp_path / "still.txt"
    still.write_text("0 1 0 0\n10 1 0 0\n20 1 0 0\n0 2 3 3\n10 2 3 3\n0 3 5 1\n10 3 5 1\n")
    out = tmp_path / "out"
    argv = ["evaluate", "--method", method, "--data", str(still), "--split", "all"]
    assert main([*argv, "--out", str(out)]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith("deepmotion: error: nobody moves: the mean speed of every usable")
    assert "straight_line" in err[-1] and "StraightLinePolicy" not in err[-1]
    assert not out.exists()


def test_an_onnx_method_that_is_no_name_is_refused(tmp_path, synthetic_dir, capsys) -> None:
    pytest.importorskip("torch")
    pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    from tests.export.test_onnx_metadata import _edit_metadata, _export

    path = _edit_metadata(_export("emp", tmp_path / "emp.onnx"), method="<script>alert(1)</script>")
    from deepmotion.models.onnx_policy import OnnxPolicy

    with pytest.raises(DeepMotionError, match=r"damaged deepmotion metadata \(method '<script>"):
        OnnxPolicy(path)
    out = tmp_path / "out"
    argv = ["evaluate", "--onnx", str(path), "--data", str(synthetic_dir), "--out", str(out)]
    assert main(argv) == 1
    assert "expected a method name of letters, digits and _ @ . -" in _one_error(capsys)
    assert not out.exists()
    # a sound name still loads
    ok = _edit_metadata(_export("emp", tmp_path / "ok.onnx"), method="emp")
    assert OnnxPolicy(ok).name == "emp@onnx"


@pytest.mark.parametrize(
    "action", [[0.0, -np.inf], [0.0, np.inf], [0.0, np.nan], [np.inf, 1.0], [np.nan, 1.0]]
)
def test_the_gym_env_refuses_actions_that_are_not_finite(synthetic_scene, action) -> None:
    pytest.importorskip("gymnasium")
    from deepmotion.envs import CrowdReplayEnv

    env = CrowdReplayEnv(synthetic_scene)
    env.reset(seed=0)
    with pytest.raises(DeepMotionError, match=r"an action is two finite numbers"):
        env.step(np.array(action))
    env.step(np.array([0.0, -1.0]))  # a negative finite speed is still a stop


def _bad_split(tmp_path: Path) -> Path:
    path = tmp_path / "split.json"
    split = {"seed": 0, "train_fraction": 0.67, "train": [["other", 1]], "test": [["other", 2]]}
    path.write_text(json.dumps(split))
    return path


@pytest.mark.parametrize("method", ["emp", "deepmotion_plus"])
def test_a_train_split_that_fails_leaves_no_run_folder(tmp_path, method, capsys) -> None:
    data = tmp_path / "walk.txt"
    data.write_text(WALK)
    split = _bad_split(tmp_path)
    out = tmp_path / "run"
    argv = ["train", "--method", method, "--data", str(data), "--split", str(split)]
    assert main([*argv, "--out", str(out)]) == 1
    err = _one_error(capsys)
    assert f"{split}: the split names scene(s) other that --data does not hold" in err
    assert not out.exists()
    # a folder that was there (empty) stays, empty
    out.mkdir()
    assert main([*argv, "--out", str(out)]) == 1
    assert list(out.iterdir()) == []


def test_a_run_that_fails_at_its_start_removes_the_split_it_wrote(tmp_path, monkeypatch) -> None:
    from deepmotion.data.scene import load_scene
    from deepmotion.training import train as train_module
    from deepmotion.training.train import TrainConfig, train_run

    data = tmp_path / "walk.txt"
    data.write_text(WALK)

    def fail(*args, **kwargs):
        raise DeepMotionError("no samples")

    monkeypatch.setattr(train_module, "_train", fail)
    out = tmp_path / "run"
    with pytest.raises(DeepMotionError, match="no samples"):
        train_run(TrainConfig(method="emp", epochs=1), [load_scene(data)], out)
    assert not out.exists()
    # a split.json that was there before (a run killed in its first epoch, which a new run
    # rewrites) is not this run's to remove
    out.mkdir()
    (out / "split.json").write_text("{}")
    with pytest.raises(DeepMotionError, match="no samples"):
        train_run(TrainConfig(method="emp", epochs=1), [load_scene(data)], out)
    assert (out / "split.json").is_file()
