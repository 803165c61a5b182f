"""Training speed: the wall and CPU time of one epoch of a paper network, median of repeats.

An "epoch" is what the trainer times as an epoch (``time_s`` in ``metrics.json``): one pass
over the training samples, precise batch norm over them, then the open-loop validation and
test figures. Every repeat starts a new run from the same seed (the trainer's own set-up
steps), so every repeat times the same first epoch and ends with the same metrics row, which is
returned for comparison between versions: a faster epoch must give the same row. The samples
are built once, before the timed repeats (their time is reported apart).
"""

from __future__ import annotations

import resource
import statistics
import time
from typing import Any

import numpy as np
import torch

from deepmotion.data.scene import Scene
from deepmotion.data.split import split_people
from deepmotion.models.registry import default_config
from deepmotion.training import train as trainer
from deepmotion.training.batchnorm import recompute_batch_norm
from deepmotion.training.data import RunSamples, prepare_samples

PARTS = ("train", "precise_batch_norm", "evaluation")


def _minor_faults() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt


def _timed_epoch(config: trainer.TrainConfig, data: RunSamples) -> dict[str, Any]:
    """One first epoch of a new run, as ``train_run`` sets it up and runs it."""
    model, state = trainer._new_run(config, default_config(config.method))
    model.set_speed_bias(float(np.mean(data.train.speed_mps)))
    optimizer = trainer._optimizer(model, config)
    rng = np.random.default_rng()
    rng.bit_generator.state = state.numpy_rng
    dropout = torch.Generator()
    dropout.set_state(state.torch_rng)
    model.set_dropout_generator(dropout)
    wall: dict[str, float] = {}
    cpu: dict[str, float] = {}
    faults = _minor_faults()
    loss = 0.0
    row: dict[str, Any] = {}
    for part in PARTS:
        start_wall, start_cpu = time.perf_counter(), time.process_time()
        if part == "train":
            loss = trainer.train_epoch(model, optimizer, data.train, config, rng)
        elif part == "precise_batch_norm":
            recompute_batch_norm(model, data.train)
        else:
            row = trainer._epoch_row(model, data, config, 1, loss)
        wall[part] = time.perf_counter() - start_wall
        cpu[part] = time.process_time() - start_cpu
    return {"wall": wall, "cpu": cpu, "faults": _minor_faults() - faults, "row": row}


def bench_training(
    scenes: list[Scene],
    *,
    method: str = "deepmotion_lstm",
    repeats: int = 3,
    seed: int = 0,
    max_people: int | None = None,
    threads: int = 1,
) -> dict[str, Any]:
    """Median wall and CPU seconds of one epoch of ``method`` on ``scenes`` (seeded split, as
    ``deepmotion train --seed``), over ``repeats`` runs with ``threads`` torch threads."""
    config = trainer.TrainConfig(method=method, seed=seed, max_people=max_people, threads=threads)
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        start = time.perf_counter()
        data = prepare_samples(
            scenes,
            split_people(scenes, seed=seed),
            seed=seed,
            validation_fraction=config.validation_fraction,
            max_people=max_people,
            lidar_range_m=config.lidar_range_m,
        )
        samples_s = time.perf_counter() - start
        runs = [_timed_epoch(config, data) for _ in range(repeats)]
    finally:
        torch.set_num_threads(previous)
    totals = [sum(r["wall"].values()) for r in runs]
    return {
        "benchmark": "training",
        "method": method,
        "scenes": [s.name for s in scenes],
        "seed": seed,
        "threads": threads,
        "repeats": repeats,
        "samples": data.sizes(),
        "samples_s": samples_s,
        "epoch_s": statistics.median(totals),
        "epoch_cpu_s": statistics.median(sum(r["cpu"].values()) for r in runs),
        "parts_s": {p: statistics.median(r["wall"][p] for r in runs) for p in PARTS},
        "parts_cpu_s": {p: statistics.median(r["cpu"][p] for r in runs) for p in PARTS},
        "minor_page_faults": int(statistics.median(r["faults"] for r in runs)),
        "times_s": totals,
        "same_metrics_every_run": all(r["row"] == runs[0]["row"] for r in runs),
        "metrics": runs[0]["row"],
    }
