"""The cost of the simulated crowds: episode-steps per second of a policy in each world.

:func:`bench_crowd` runs one method (``sfm`` by default) on the same episodes with the replayed
people, with the reactive (social force) crowd, the power-law crowd and with the ORCA crowd
(when pyrvo is installed), alternating the worlds ``repeats`` times back to back (so that a busy machine slows
all alike), and reports each world's median episode-steps per second (the robots' steps summed
over the episodes, divided by the wall time of the whole evaluation, the crowd's run-on for
the disturbance included) and the ratios to replay (``slowdown``: reactive's;
``slowdowns``: every simulated crowd's).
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
from deepmotion.simulator.orca_crowd import orca_available


def bench_crowd(
    scenes: Sequence[Scene],
    people: Mapping[str, Sequence[int]],
    *,
    method: str = "sfm",
    train_speed_mps: float | None = None,
    repeats: int = 3,
    sim: SimConfig | None = None,
    modes: Sequence[str] | None = None,
) -> dict:
    """Episode-steps/s of ``method`` on ``people`` ({scene name: ids}) in each crowd mode of
    ``modes`` (default every mode, orca only when pyrvo is installed; replay and reactive
    always)."""
    sim = sim or SimConfig()
    if modes is None:
        modes = [m for m in CROWD_MODES if m != "orca" or orca_available()]
    modes = [m for m in CROWD_MODES if m in set(modes) | {"replay", "reactive"}]
    times: dict[str, list[float]] = {mode: [] for mode in modes}
    steps: dict[str, int] = {}
    for _ in range(repeats):
        for mode in modes:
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
        "modes": list(modes),
    }
    for mode in modes:
        median = statistics.median(times[mode])
        out[mode] = {
            "episode_steps": steps[mode],
            "median_s": median,
            "episode_steps_per_s": steps[mode] / median,
            "times_s": times[mode],
        }
    replay = out["replay"]["episode_steps_per_s"]
    out["slowdowns"] = {m: replay / out[m]["episode_steps_per_s"] for m in modes if m != "replay"}
    out["slowdown"] = out["slowdowns"]["reactive"]
    return out
