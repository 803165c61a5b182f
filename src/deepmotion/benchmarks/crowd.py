"""The cost of the reactive crowd: episode-steps per second of a policy in both worlds.

:func:`bench_crowd` runs one method (``sfm`` by default) on the same episodes with the replayed
people and with the reactive crowd, alternating the two worlds ``repeats`` times back to back
(so that a busy machine slows both alike), and reports each world's median episode-steps per
second (the robots' steps summed over the episodes, divided by the wall time of the whole
evaluation, the crowd's run-on for the disturbance included) and their ratio.
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from collections.abc import Mapping, Sequence

from deepmotion.data.scene import Scene
from deepmotion.evaluation.baselines import baseline_method
from deepmotion.evaluation.runner import run_method
from deepmotion.simulator.config import CROWD_MODES, SimConfig


def bench_crowd(
    scenes: Sequence[Scene],
    people: Mapping[str, Sequence[int]],
    *,
    method: str = "sfm",
    train_speed_mps: float | None = None,
    repeats: int = 3,
    sim: SimConfig | None = None,
) -> dict:
    """Episode-steps/s of ``method`` on ``people`` ({scene name: ids}) in each crowd mode."""
    sim = sim or SimConfig()
    times: dict[str, list[float]] = {mode: [] for mode in CROWD_MODES}
    steps: dict[str, int] = {}
    for _ in range(repeats):
        for mode in CROWD_MODES:
            source = baseline_method(method, train_speed_mps=train_speed_mps)
            start = time.perf_counter()
            records = run_method(source, scenes, people, dataclasses.replace(sim, crowd=mode))
            times[mode].append(time.perf_counter() - start)
            steps[mode] = sum(r.steps for r in records)
    out: dict = {
        "benchmark": "crowd",
        "method": method,
        "scenes": [s.name for s in scenes],
        "episodes": sum(len(v) for v in people.values()),
        "repeats": repeats,
    }
    for mode in CROWD_MODES:
        median = statistics.median(times[mode])
        out[mode] = {
            "episode_steps": steps[mode],
            "median_s": median,
            "episode_steps_per_s": steps[mode] / median,
            "times_s": times[mode],
        }
    out["slowdown"] = out["replay"]["episode_steps_per_s"] / out["reactive"]["episode_steps_per_s"]
    return out
