"""The execution layer: the same results in task order whatever runs them, one torch thread
per task, errors as they were raised, a clear message without Ray."""

from __future__ import annotations

import math
import os
import sys

import pytest
import torch

from deepmotion.errors import DeepMotionError
from deepmotion.pipeline.executor import (
    LocalExecutor,
    RayExecutor,
    Task,
    make_executor,
    start_order,
)


@pytest.mark.slow
def test_local_processes_give_the_in_process_results_in_task_order() -> None:
    tasks = [Task(f"f{n}", math.factorial, (n,)) for n in (12, 3, 7, 1)]
    tasks.append(Task("threads", torch.get_num_threads))
    seen = []
    with LocalExecutor(2) as pool:
        parallel = pool.run(tasks, on_done=lambda i, task, result: seen.append(task.name))
        again = pool.run(tasks[:2])  # the workers are kept between runs
    assert parallel == LocalExecutor(1).run(tasks) == [479001600, 6, 5040, 1, 1]
    assert again == [479001600, 6]
    assert sorted(seen) == sorted(t.name for t in tasks)


@pytest.mark.slow
def test_a_task_error_reaches_the_caller() -> None:
    bad = [Task("ok", math.factorial, (3,)), Task("bad", LocalExecutor, (0,))]
    with LocalExecutor(2) as pool, pytest.raises(DeepMotionError, match="--jobs must be >= 1"):
        pool.run(bad)
    with pytest.raises(DeepMotionError, match="--jobs must be >= 1"):
        make_executor(jobs=0)


def test_without_ray_the_error_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(DeepMotionError, match=r"pip install 'deepmotion\[ray\]'"):
        RayExecutor("auto")
    with pytest.raises(DeepMotionError, match="deepmotion"):
        make_executor(ray_address="auto")


def test_start_order_lets_the_workers_finish_together() -> None:
    # deepmotion_plus, deepmotion_lstm, deepmotion_conv, grp, emp (seconds, as measured).
    costs = [411.0, 316.0, 338.0, 395.0, 148.0]

    def finish(order: list[int], workers: int) -> float:
        free = [0.0] * workers
        for i in order:
            free[free.index(min(free))] += costs[i]
        return max(free)

    longest_first = [0, 3, 2, 1, 4]
    assert start_order(costs, 1) == longest_first
    assert start_order(costs, None) == longest_first  # workers unknown (a Ray cluster)
    best = start_order(costs, 2)
    assert sorted(best) == list(range(5))
    assert finish(longest_first, 2) == 875.0  # plus+lstm+emp | grp+conv
    assert finish(best, 2) == 806.0  # plus+grp | conv+lstm+emp: the best split there is
    assert start_order(costs * 2, 2) == sorted(range(10), key=lambda i: -(costs * 2)[i])


SLOW_TASK = """
import os, time
from pathlib import Path

def mark_and_sleep(path):
    Path(path).write_text(str(os.getpid()))
    time.sleep(120)
"""

PARENT = """
import sys
from slow_task import mark_and_sleep
from deepmotion.pipeline.executor import LocalExecutor, Task
tasks = [Task(f"slow{i}", mark_and_sleep, (f"{sys.argv[1]}/worker{i}",)) for i in range(2)]
LocalExecutor(2).run(tasks)
"""


def _alive(pid: int) -> bool:
    """True if ``pid`` runs (a zombie, dead and not yet reaped, is not alive)."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            state = next(line for line in fh if line.startswith("State:"))
    except (FileNotFoundError, ProcessLookupError, StopIteration):
        return False
    return "Z" not in state.split()[1]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.slow
def test_workers_die_with_their_parent_when_it_is_killed(tmp_path) -> None:
    import os
    import signal
    import subprocess
    import time
    from pathlib import Path

    (tmp_path / "slow_task.py").write_text(SLOW_TASK)
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root / "src"), str(tmp_path)])}
    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(tmp_path)], env=env)
    marks = [tmp_path / "worker0", tmp_path / "worker1"]
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 90
        while not all(m.is_file() and m.read_text() for m in marks):
            assert parent.poll() is None and time.monotonic() < deadline, "no workers started"
            time.sleep(0.1)
        workers = [int(m.read_text()) for m in marks]
        assert all(_alive(pid) for pid in workers)
        parent.send_signal(signal.SIGKILL)  # kill -9: the parent runs no clean-up at all
        parent.wait(timeout=10)
        deadline = time.monotonic() + 5
        while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [pid for pid in workers if _alive(pid)], "workers outlived their parent"
    finally:
        parent.kill()
        for pid in workers:  # the workers this test started, if the assertion failed
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


def _children(pid: int) -> list[int]:
    """The pids of ``pid``'s children (every thread's), from /proc."""
    found: list[int] = []
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except FileNotFoundError:
        return found
    for tid in tasks:
        try:
            with open(f"/proc/{pid}/task/{tid}/children") as fh:
                found += [int(c) for c in fh.read().split()]
        except FileNotFoundError:
            continue
    return found


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            return fh.read().replace(b"\0", b" ").decode(errors="replace")
    except FileNotFoundError:
        return ""


def _is_worker(pid: int) -> bool:
    """A pool worker (a spawned process), not the pool's resource tracker."""
    return _alive(pid) and "spawn_main" in _cmdline(pid)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.slow
def test_kill_9_of_a_reproduce_with_two_jobs_leaves_no_worker(synthetic_dir, tmp_path) -> None:
    """The issue's own case: ``deepmotion reproduce --jobs 2`` killed with SIGKILL while its
    two workers train; no worker is alive 5 s later."""
    import signal
    import subprocess
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root / "src")}
    cmd = [sys.executable, "-m", "deepmotion.cli.main", "reproduce", "--data", str(synthetic_dir)]
    cmd += ["--out", str(tmp_path / "out"), "--networks", "emp", "grp", "--jobs", "2"]
    cmd += ["--no-progress"]
    parent = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 120
        # Both workers started and training (each has written into its run folder).
        while (
            len(list((tmp_path / "out" / "runs").glob("*/split.json"))) < 2
            or len(workers := [pid for pid in _children(parent.pid) if _is_worker(pid)]) < 2
        ):
            assert parent.poll() is None, f"reproduce ended early ({parent.returncode})"
            assert time.monotonic() < deadline, f"no two trainings under way ({workers})"
            time.sleep(0.1)
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=10)
        deadline = time.monotonic() + 5
        while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        alive = [(pid, _cmdline(pid)) for pid in workers if _alive(pid)]
        assert not alive, f"workers outlived their parent: {alive}"
    finally:
        parent.kill()
        for pid in workers:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
