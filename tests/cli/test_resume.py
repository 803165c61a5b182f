"""``reproduce`` interrupted in the middle of a training (SIGINT, as Ctrl-C sends) says what it
saved and how to continue; resumed with ``--resume`` on two processes it ends with the
``results.json`` of an uninterrupted one-process run (timings aside)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import deepmotion
from deepmotion.cli.main import main
from tests.helpers import without_timings


def _args(data: Path, out: Path, jobs: int) -> list[str]:
    # Two paper networks of two epochs on a few people: small, but emp saves its first epoch
    # long before grp has finished.
    return [
        "reproduce", "--data", str(data), "--out", str(out), "--quick", "--networks", "emp",
        "grp", "--epochs", "2", "--test-people", "4", "--max-steps", "20", "--jobs", str(jobs),
        "--no-progress",
    ]  # fmt: skip


@pytest.mark.slow
def test_an_interrupted_reproduce_resumes_to_the_uninterrupted_results(
    synthetic_dir: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "interrupted"
    env = {**os.environ, "PYTHONPATH": str(Path(deepmotion.__file__).parents[1])}
    cmd = [sys.executable, "-m", "deepmotion.cli.main", *_args(synthetic_dir, out, 2)]
    # A shell that starts the tests in the background hands them SIGINT ignored, and a child
    # would inherit that: give the command Ctrl-C's default behaviour, as in a terminal.
    proc = subprocess.Popen(
        cmd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 300
    # metrics.json: written after last.pt, so the epoch it counts is saved (the message reads it)
    while not list(out.glob("runs/*/metrics.json")) and proc.poll() is None:
        assert time.monotonic() < deadline, "no epoch saved in 5 minutes"
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert "reproduce interrupted; saved so far:" in err
    assert "epochs saved in" in err and "(resumes at epoch 2)" in err  # mid-training
    assert "--jobs 2 --no-progress --resume" in err.splitlines()[-2]
    assert not (out / "results.json").exists()

    assert main([*_args(synthetic_dir, out, 2), "--resume"]) == 0
    said = capsys.readouterr().out
    assert "resuming" in said and "(resumes at epoch 2)" in said
    plain = tmp_path / "plain"
    assert main(_args(synthetic_dir, plain, 1)) == 0
    resumed = json.loads((out / "results.json").read_text())
    uninterrupted = json.loads((plain / "results.json").read_text())
    assert without_timings(resumed) == without_timings(uninterrupted)
    # Both trainings went through every epoch, resumed or not.
    assert resumed["config"]["training"]["emp"]["epochs"] == 2
    assert resumed["config"]["training"]["grp"]["epochs"] == 2


def test_resume_refuses_when_nothing_was_saved(synthetic_dir: Path, tmp_path: Path, capsys) -> None:
    assert main([*_args(synthetic_dir, tmp_path / "new", 1), "--resume"]) == 1
    assert "nothing to resume" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
