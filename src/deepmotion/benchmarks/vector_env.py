"""Vector-env throughput: env-steps per second of ``CrowdReplayVectorEnv`` against single envs.

For each crowd mode and each N, :func:`bench_vector_env` resets the vector env of N slots,
steps it ``warmup_steps`` times untimed (every robot walks at its goal at 1.3 m/s; episodes end
and autoreset, so the slots run episodes started at different steps, as in training), then
times ``repeats`` back-to-back windows of ``steps`` steps (autoresets included) and reports
N * steps / the median window, in wall and in CPU seconds (a busy machine slows the wall clock
more). The baseline steps ``CrowdReplayEnv`` one env at a time with the same policy, warm-up and
autoreset: its rate per env-step does not depend on how many envs take turns, so it is measured
once per mode on ``min(max N, single_envs)`` envs, and the ratio is vector / single.
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from collections.abc import Callable, Sequence

import numpy as np

from deepmotion.data.scene import Scene
from deepmotion.envs import CrowdReplayEnv, CrowdReplayVectorEnv
from deepmotion.simulator.config import SimConfig

SIZES = (1, 64, 256, 1024)
WALK_MPS = 1.3


def _at_goal(robot_xy_m: np.ndarray, goal_xy_m: np.ndarray) -> np.ndarray:
    """Actions (N, 2) float32: at the goal, at ``WALK_MPS``."""
    offset = goal_xy_m - robot_xy_m
    heading = np.degrees(np.arctan2(offset[..., 1], offset[..., 0])) % 360.0
    return np.stack([heading, np.full_like(heading, WALK_MPS)], axis=-1).astype(np.float32)


class _VectorLoop:
    """The vector env driven at the goal; ``run(steps)`` returns wall and CPU seconds."""

    def __init__(self, env: CrowdReplayVectorEnv):
        self.env = env
        self.info = env.reset(seed=0)[1]

    def run(self, steps: int) -> tuple[float, float]:
        start = time.perf_counter(), time.process_time()
        for _ in range(steps):
            info = self.info
            self.info = self.env.step(_at_goal(info["robot_xy_m"], info["goal_xy_m"]))[4]
        return time.perf_counter() - start[0], time.process_time() - start[1]


class _SingleLoop:
    """Single envs taking turns, each reset by hand when its episode ends (the vector env's
    autoreset); ``run(steps)`` steps each env ``steps`` times."""

    def __init__(self, envs: list[CrowdReplayEnv]):
        self.envs = envs
        self.infos = [env.reset(seed=i)[1] for i, env in enumerate(envs)]

    def run(self, steps: int) -> tuple[float, float]:
        start = time.perf_counter(), time.process_time()
        for _ in range(steps):
            for i, env in enumerate(self.envs):
                action = _at_goal(self.infos[i]["robot_xy_m"], self.infos[i]["goal_xy_m"])
                _, _, terminated, truncated, self.infos[i] = env.step(action)
                if terminated or truncated:
                    self.infos[i] = env.reset()[1]
        return time.perf_counter() - start[0], time.process_time() - start[1]


def _median_s(
    loop: _VectorLoop | _SingleLoop, steps: int, repeats: int, warmup_steps: int
) -> tuple[float, float, list[float]]:
    """The median wall and CPU seconds of ``repeats`` back-to-back windows of ``steps``
    steps, after ``warmup_steps`` untimed ones; and the wall times."""
    loop.run(warmup_steps)
    times = [loop.run(steps) for _ in range(repeats)]
    wall = [t[0] for t in times]
    return statistics.median(wall), statistics.median(t[1] for t in times), wall


def bench_vector_env(
    scene: Scene,
    *,
    sizes: Sequence[int] = SIZES,
    crowds: Sequence[str] = ("replay", "reactive"),
    steps: int = 10,
    repeats: int = 3,
    single_envs: int = 64,
    warmup_steps: int = 30,
    sim: SimConfig | None = None,
    lidar_caster: str = "exact",
    on_row: Callable[[dict], None] | None = None,
) -> dict:
    """Env-steps/s (wall and CPU) of the vector env at each N in ``sizes`` and of single
    envs, per crowd, both with ``lidar_caster``; ``on_row`` gets each vector row as it is
    measured."""
    sim = sim or SimConfig()
    out: dict = {
        "benchmark": "vector_env",
        "scene": scene.name,
        "lidar_range_m": sim.lidar_range_m,
        "steps": steps,
        "repeats": repeats,
        "warmup_steps": warmup_steps,
        "lidar_caster": lidar_caster,
        "modes": {},
    }
    for crowd in crowds:
        config = dataclasses.replace(sim, crowd=crowd)
        envs = [
            CrowdReplayEnv(scene, config=config, lidar_caster=lidar_caster)
            for _ in range(min(max(sizes), single_envs))
        ]
        single_s, single_cpu_s, single_times = _median_s(
            _SingleLoop(envs), steps, repeats, warmup_steps
        )
        single_rate = len(envs) * steps / single_s
        single_cpu_rate = len(envs) * steps / single_cpu_s
        rows = []
        for n in sizes:
            start = time.perf_counter()
            env = CrowdReplayVectorEnv(n, scene, config=config, lidar_caster=lidar_caster)
            build_s = time.perf_counter() - start
            median, cpu_s, times = _median_s(_VectorLoop(env), steps, repeats, warmup_steps)
            rows.append(
                {
                    "crowd": crowd,
                    "num_envs": n,
                    "build_s": build_s,
                    "median_s": median,
                    "times_s": times,
                    "env_steps_per_s": n * steps / median,
                    "ratio_to_single": n * steps / median / single_rate,
                    "cpu_s": cpu_s,
                    "env_steps_per_cpu_s": n * steps / cpu_s,
                    "cpu_ratio_to_single": n * steps / cpu_s / single_cpu_rate,
                    "cohorts_at_end": env.cohorts,
                }
            )
            if on_row is not None:
                on_row(rows[-1])
            env.close()
        out["modes"][crowd] = {
            "single_env_steps_per_s": single_rate,
            "single_env_steps_per_cpu_s": single_cpu_rate,
            "single_envs": len(envs),
            "single_times_s": single_times,
            "vector": rows,
        }
    return out
