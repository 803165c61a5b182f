"""Output folders: the user's files are never overwritten, and one command writes a folder at a
time (an advisory lock released when its holder dies)."""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from deepmotion.cli.main import main

LOCK = ".deepmotion.lock"


def _train(data: Path, out: Path, *extra: str) -> list[str]:
    return ["train", "--method", "emp", "--data", str(data), "--out", str(out), *extra]


def _one_line_error(capsys: pytest.CaptureFixture) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert err.startswith("deepmotion: error: "), err
    return err


@contextmanager
def _held_lock(folder: Path) -> Iterator[None]:
    """Hold the folder's lock as another deepmotion command would (a separate open file)."""
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / LOCK, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    try:
        yield
    finally:
        os.close(fd)


@pytest.mark.parametrize(
    "files",
    [
        {"metrics.json": '{"mine": true}\n', "notes.txt": "my notes\n"},
        {"metrics.json": '{"mine": true}\n'},  # a run writes metrics.json only after last.pt
    ],
)
def test_train_refuses_a_folder_holding_the_users_files(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture, files: dict[str, str]
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    for name, text in files.items():
        (out / name).write_text(text)
    assert main(_train(synthetic_dir, out, "--epochs", "1", "--max-people", "6")) == 1
    err = _one_line_error(capsys)
    assert str(out) in err and "not a training run's own" in err and "metrics.json" in err
    assert {p.name: p.read_text() for p in out.iterdir()} == files  # untouched, nothing added


def test_train_into_a_folder_with_last_pt_still_needs_resume(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "last.pt").write_bytes(b"whatever")
    assert main(_train(synthetic_dir, out)) == 1
    assert "--resume" in _one_line_error(capsys)
    assert [p.name for p in out.iterdir()] == ["last.pt"]


def test_train_refuses_a_folder_another_command_is_writing(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "run"
    with _held_lock(out):
        assert main(_train(synthetic_dir, out)) == 1
        err = _one_line_error(capsys)
    assert str(out) in err and "another deepmotion command is writing" in err
    assert [p.name for p in out.iterdir()] == [LOCK]  # no split.json, nothing else


@pytest.mark.parametrize("command", ["evaluate", "reproduce", "demo"])
def test_pipeline_commands_refuse_a_folder_another_command_is_writing(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture, command: str
) -> None:
    out = tmp_path / "out"
    argv = {
        "evaluate": ["evaluate", "--method", "human_replay", "--data", str(synthetic_dir)],
        "reproduce": ["reproduce", "--quick", "--data", str(synthetic_dir)],
        "demo": ["demo", "--no-progress"],
    }[command]
    with _held_lock(out):
        assert main([*argv, "--out", str(out)]) == 1
        err = _one_line_error(capsys)
    assert str(out) in err and "another deepmotion command is writing" in err
    assert [p.name for p in out.iterdir()] == [LOCK]


def test_a_lock_file_left_by_a_killed_command_is_not_content(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "eval"
    out.mkdir()
    (out / LOCK).write_bytes(b"")  # nobody holds it
    argv = ["evaluate", "--method", "human_replay", "--data", str(synthetic_dir), "--out"]
    assert main([*argv, str(out), "--no-figures", "--max-steps", "5"]) == 0
    assert (out / "results.json").is_file() and not (out / LOCK).exists()


def test_the_lock_dies_with_its_holder(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    folder.mkdir()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\n"
            "from deepmotion.locking import folder_lock\n"
            f"with folder_lock({str(folder)!r}):\n"
            "    print('locked', flush=True)\n"
            "    time.sleep(60)\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        from deepmotion.errors import DeepMotionError
        from deepmotion.locking import folder_lock

        with pytest.raises(DeepMotionError, match="another deepmotion command"):
            with folder_lock(folder):
                pass
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=10)
    finally:
        holder.kill()
        holder.wait()
    assert (folder / LOCK).exists()  # kill -9 left the file, but not the lock
    with folder_lock(folder):
        pass
    assert list(folder.iterdir()) == []
