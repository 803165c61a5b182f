"""Options that would take more than the machine has are bounded before the work: a render
longer than a GIF can hold, a LiDAR benchmark batch of millions, more --jobs than cores."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from deepmotion.cli.main import main
from deepmotion.cli.run_options import executor_of

SRC = str(Path(__file__).parents[2] / "src")


def test_render_refuses_more_steps_than_a_gif_holds(
    synthetic_dir, synthetic_scene, tmp_path, capsys
):
    out = tmp_path / "long.gif"
    person = synthetic_scene.usable_people[0]
    argv = ["render", "--method", "straight_line", "--data", str(synthetic_dir)]
    argv += ["--person", str(person), "--out", str(out), "--max-steps", "100000"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "--max-steps must be in [1, 1,000] for an animation" in err and "100,000" in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_bench_lidar_refuses_a_batch_of_millions_in_one_line(synthetic_dir) -> None:
    code = textwrap.dedent(
        f"""
        import resource, sys
        sys.path.insert(0, {SRC!r})
        from deepmotion.cli.main import main
        cap = 2 * 2**30
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
        sys.exit(main(["bench", "lidar", "--data", {str(synthetic_dir)!r},
                       "--batch", "100000000", "--repeats", "1"]))
        """
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 1, run.stderr[-2000:]
    assert "Traceback" not in run.stderr and run.stderr.count("\n") == 1
    assert "--batch 100,000,000 robots" in run.stderr and "at most 65,536" in run.stderr


def test_more_jobs_than_cores_run_one_per_core_and_say_so(capsys) -> None:
    cores = len(os.sched_getaffinity(0))
    executor = executor_of(argparse.Namespace(jobs=1000, ray_address=None))
    assert executor.jobs == cores
    err = capsys.readouterr().err
    assert f"deepmotion: note: --jobs 1000 is more than the {cores} core" in err
    assert f"running {cores} at once" in err
    # as many as the cores, or fewer: as asked, and nothing said
    assert executor_of(argparse.Namespace(jobs=cores, ray_address=None)).jobs == cores
    assert executor_of(argparse.Namespace(jobs=1, ray_address=None)).jobs == 1
    assert capsys.readouterr().err == ""


def test_a_ray_cluster_keeps_its_jobs() -> None:
    from deepmotion.cli.run_options import capped_jobs

    assert capped_jobs(1000, "ray://head:10001") == 1000
    assert capped_jobs(None, None) is None
