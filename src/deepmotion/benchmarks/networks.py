"""Network speed: policy-step latency at batch 1 and throughput at batch 256, on one thread.

A "policy step" is :meth:`NetworkPolicy.act` on an observation: numpy -> torch, the network
(fast inference path), argmax and clipping; for ``deepmotion_plus`` also behind its detour
round walls (``detour_policy_*``: on these random scans its wall search runs at every step,
more often than on recorded ones, which ``deepmotion bench detour --checkpoint`` times). The plain PyTorch forward of the training module is
timed beside it, and for each network the operators where the plain forward spends its time
(torch profiler, self CPU time per step). Fresh weights by default; ``checkpoints`` times
trained networks (``deepmotion bench networks --checkpoint best.pt``): a trained network can be
slower than a fresh one where its weights hold subnormal numbers, which the policy flushes to
zero (:func:`deepmotion.models.fast.flush_denormals`).
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np
import torch

from deepmotion.benchmarks.inputs import state_observation
from deepmotion.benchmarks.timing import median_seconds
from deepmotion.models.base import StateNetwork
from deepmotion.models.cost import model_cost
from deepmotion.models.detour import with_detour
from deepmotion.models.names import DETOUR_METHODS
from deepmotion.models.policy import NetworkPolicy, runtime_policy
from deepmotion.models.registry import METHODS, build_model
from deepmotion.simulator.constants import LIDAR_RANGE_M
from deepmotion.simulator.policy import Observation


def _observation(n: int, rng: np.random.Generator) -> Observation:
    state = rng.uniform(0.5, LIDAR_RANGE_M, (n, 2, 721)).astype(np.float32)
    state[:, :, 360:720] = 0.0
    state[np.arange(n), :, 360 + rng.integers(0, 360, n)] = 1.0
    return state_observation(state)


def _top_ops(
    model: torch.nn.Module, x: torch.Tensor, hidden: torch.Tensor | None, steps: int = 50
) -> list[dict]:
    from torch.profiler import profile

    with torch.inference_mode():
        for _ in range(5):
            model(x, hidden)
        with profile() as prof:
            for _ in range(steps):
                model(x, hidden)
    rows = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)[:6]
    return [{"op": e.key, "self_us_per_step": e.self_cpu_time_total / steps} for e in rows]


def _latency(name: str, policy, observation: Observation, steps: int) -> dict:
    """``{name}_latency_s`` (median), ``{name}_latency_p10_s`` and ``{name}_cpu_s_per_step`` of
    ``policy.act(observation)``, each of ``steps`` steps timed on its own (sub-ms steps)."""
    policy.reset(len(observation.state))
    for _ in range(20):  # warm-up (the traced step optimises itself on its first calls)
        policy.act(observation)
    times = []
    cpu_start = time.process_time()
    for _ in range(steps):
        start = time.perf_counter()
        policy.act(observation)
        times.append(time.perf_counter() - start)
    return {
        f"{name}_cpu_s_per_step": (time.process_time() - cpu_start) / steps,
        f"{name}_latency_s": statistics.median(times),
        f"{name}_latency_p10_s": float(np.percentile(times, 10)),
    }


def bench_network(
    method: str,
    *,
    repeats: int = 7,
    small_batch: int = 1,
    large_batch: int = 256,
    steps_per_run: int = 200,
    seed: int = 0,
    model: StateNetwork | None = None,
    runtime: str = "torch",
) -> dict:
    """Latency (s) of one policy step at ``small_batch`` and steps/s at ``large_batch`` of
    ``model`` (default: a freshly initialised ``method`` network, seeded; pass a trained one,
    ``load_checkpoint``, to time what a robot will run), its network run by ``runtime``
    (``"torch"`` or ``"onnx"``: :mod:`deepmotion.models.onnx_runtime`; the plain PyTorch
    forward is timed beside it either way).

    Latency: the median (and 10th percentile) of ``repeats * steps_per_run`` individually timed
    steps, and the process CPU time per step; on a shared machine the wall-clock median of
    whole loops also counts the time the process waits for a core, which per-step medians and
    CPU time do not.
    """
    rng = np.random.default_rng(seed)
    if model is None:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            model = build_model(method).eval()
    policy = runtime_policy(model, method, method, runtime)
    plain = NetworkPolicy(model, method, fast=False)
    obs1 = _observation(small_batch, rng)
    results: dict = {
        "benchmark": "networks",
        "method": method,
        "runtime": runtime,
        **model_cost(model),
    }
    timed = [("policy", policy), ("plain", plain)]
    if method in DETOUR_METHODS:  # the step a robot runs: the network behind its detour
        timed.append(("detour_policy", with_detour(policy, method)))
    for name, pol in timed:
        results.update(_latency(name, pol, obs1, repeats * steps_per_run))
    obs_large = _observation(large_batch, rng)
    policy.reset(large_batch)
    median, _ = median_seconds(lambda: policy.act(obs_large), repeats=repeats)
    results.update(
        small_batch=small_batch,
        large_batch=large_batch,
        large_batch_step_s=median,
        throughput_steps_per_s=large_batch / median,
        repeats=repeats,
    )
    x = torch.from_numpy(obs1.state)
    results["plain_forward_top_ops"] = _top_ops(model, x, model.initial_hidden(small_batch))
    return results


def bench_networks(
    methods: tuple[str, ...] = METHODS,
    *,
    repeats: int = 7,
    threads: int = 1,
    steps_per_run: int = 200,
    checkpoints: tuple[str | Path, ...] = (),
    runtime: str = "torch",
) -> list[dict]:
    """:func:`bench_network` for each method (fresh weights) and each trained checkpoint, with
    ``threads`` torch threads (restored after), the networks run by ``runtime``."""
    from deepmotion.models.checkpoint import load_checkpoint

    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        results = [
            dict(
                bench_network(m, repeats=repeats, steps_per_run=steps_per_run, runtime=runtime),
                threads=threads,
            )
            for m in methods
        ]
        for path in checkpoints:
            model, meta = load_checkpoint(path)
            row = bench_network(
                meta.method,
                repeats=repeats,
                steps_per_run=steps_per_run,
                model=model,
                runtime=runtime,
            )
            results.append(dict(row, threads=threads, checkpoint=str(path)))
        return results
    finally:
        torch.set_num_threads(previous)
