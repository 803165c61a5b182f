"""What ``--resume`` does with a training folder, read from the files alone."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deepmotion.errors import DeepMotionError
from deepmotion.pipeline.resume import clear_run, resume_mode, running_runs, saved_lines

PLUS = {"round_epochs": [1, 1], "seed": 0}


def test_paper_networks_resume_from_last_pt_and_start_over_without_it(tmp_path: Path) -> None:
    run = tmp_path / "emp"
    assert resume_mode("emp", run) == "new"
    run.mkdir()
    (run / "split.json").write_text("{}")  # killed in its first epoch
    assert resume_mode("emp", run) == "new"
    (run / "last.pt").write_bytes(b"")
    assert resume_mode("emp", run) == "resume"
    metrics = {"config": {"epochs": 4}, "epochs": [{"epoch": 1}], "finished": False}
    (run / "metrics.json").write_text(json.dumps(metrics))
    assert running_runs({"emp": run}) == "emp epoch 1/4"
    assert "resumes at epoch 2" in saved_lines({"emp": run})[0]


def test_deepmotion_plus_keeps_a_finished_run_and_resumes_an_unfinished_one(
    tmp_path: Path,
) -> None:
    run = tmp_path / "plus"
    run.mkdir()
    (run / "split.json").write_text("{}")  # killed before its first epoch was saved
    assert resume_mode("deepmotion_plus", run, PLUS) == "restart"
    assert "no epoch saved yet" in saved_lines({"deepmotion_plus": run})[0]
    (run / "last.pt").write_bytes(b"")  # epochs of round 0 saved
    assert resume_mode("deepmotion_plus", run, PLUS) == "resume"
    assert "a training state saved in" in saved_lines({"deepmotion_plus": run})[0]
    (run / "best.pt").write_bytes(b"")
    (run / "rollouts_1.npz").write_bytes(b"")
    (run / ".rollouts_1.npz.abc123.tmp").write_bytes(b"")
    (run / "metrics.json").write_text(json.dumps({"config": PLUS, "rounds": [{}]}))
    (run / "notes.txt").write_text("mine")
    assert resume_mode("deepmotion_plus", run, PLUS) == "resume"
    assert "1 of 2 rounds done" in saved_lines({"deepmotion_plus": run})[0]
    assert running_runs({"deepmotion_plus": run}) == "deepmotion_plus round 1/2"
    (run / "metrics.json").write_text(json.dumps({"config": PLUS, "rounds": [{}, {}]}))
    assert resume_mode("deepmotion_plus", run, PLUS) == "done"
    with pytest.raises(DeepMotionError, match="other settings"):
        resume_mode("deepmotion_plus", run, {**PLUS, "seed": 1})
    # a run written before mirror_fraction existed trained without mirrors: it is the same
    # run as one asked for with mirror_fraction 0, and another one than with mirrors
    assert resume_mode("deepmotion_plus", run, {**PLUS, "mirror_fraction": 0.0}) == "done"
    with pytest.raises(DeepMotionError, match=r"other settings \(mirror_fraction\)"):
        resume_mode("deepmotion_plus", run, {**PLUS, "mirror_fraction": 0.5})
    clear_run(run)
    assert [p.name for p in run.iterdir()] == ["notes.txt"]  # only the run's own files go
