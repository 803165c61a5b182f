"""The whole experiment of the paper's Table I: train four networks, evaluate every row, report.

``run_reproduce`` trains ``deepmotion_lstm``, ``deepmotion_conv``, ``grp`` and ``emp`` on one
shared, seeded split (via :func:`deepmotion.training.train.train_run`), evaluates them and the
non-learned rows (SPEC section 3) on the split's test people with a 30 m LiDAR, evaluates
``deepmotion_lstm`` again with a 6 m LiDAR without retraining (row ``deepmotion_lstm@6m``), and
writes ``results.json``, ``results.md``, ``split.json`` and ``figures/`` into the output folder.

Output folder layout::

    OUT/results.json  results.md  split.json  episodes.json (per-episode figures)
    OUT/runs/METHOD/  (each training run: best checkpoint, split.json, metrics.json, curve)
    OUT/figures/paths.png  scan.png  training_curves.png
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from deepmotion import __version__
from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.baselines import BASELINES, make_baseline, mean_speed_of_people
from deepmotion.evaluation.results import build_results, write_episodes, write_results
from deepmotion.evaluation.runner import Evaluation, evaluate_policy
from deepmotion.simulator.policy import Policy
from deepmotion.simulator.replay import SimConfig
from deepmotion.training.split import Split, split_people

LEARNED = ("deepmotion_lstm", "deepmotion_conv", "grp", "emp")
# Share of the training time budget each network gets: the paper's network gets the most.
BUDGET_SHARE = {"deepmotion_lstm": 0.5, "deepmotion_conv": 1 / 6, "grp": 1 / 6, "emp": 1 / 6}


class _BudgetReached(Exception):
    """Raised from the end of an epoch when the next one would exceed the time budget."""


SHORT_RANGE_KEY = "deepmotion_lstm@6m"


@dataclass(frozen=True)
class ReproduceConfig:
    """Settings of one reproduction. Lengths in metres.

    ``epochs`` None keeps the training defaults (``TrainConfig``); ``max_people`` limits the
    people trained on per run and ``max_test_people`` the test people evaluated (None: all).
    ``train_minutes`` is an optional wall-clock budget for all four trainings together (None, the
    default: none), shared out by :data:`BUDGET_SHARE`; a run stops after the epoch at which its
    next epoch (estimated as long as its last) would overrun its share, and keeps its best
    checkpoint so far. With a budget the number of epochs depends on the machine's speed
    (results.json records it), so the default has none: the same command and seed give the same
    numbers; the default epochs and early stopping fit 45 minutes on a 2-core machine.
    ``quick_config()`` gives the few-epochs, few-people settings the tests and the demo use.
    """

    seed: int = 0
    epochs: int | None = None
    max_people: int | None = None
    max_test_people: int | None = None
    lidar_range_m: float = 30.0
    short_lidar_range_m: float = 6.0
    max_steps: int = 400  # episode step limit (SPEC section 2); lower only for smoke tests
    # Optional wall-clock cap (minutes) for slow machines; None keeps runs exactly repeatable.
    train_minutes: float | None = None
    # torch threads while evaluating: 1, since small per-step batches gain nothing from more and
    # a second thread on a shared CPU makes every forward pass many times slower.
    eval_threads: int = 1
    n_resamples: int = 2000
    n_figure_people: int = 6
    quick: bool = False

    @classmethod
    def quick_config(cls, seed: int = 0) -> ReproduceConfig:
        return cls(
            seed=seed, epochs=1, max_people=24, max_test_people=12, n_resamples=500, quick=True
        )


def check_out_dir(out_dir: str | Path, *, overwrite: bool) -> Path:
    """``out_dir`` if it is new or empty, or if ``overwrite``; never deletes anything."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise DeepMotionError("exists and is not a folder; choose another --out", file=out)
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise DeepMotionError(
            "already exists and is not empty; choose a new --out folder or pass --overwrite "
            "(files of the same name are replaced, nothing else is deleted)",
            file=out,
        )
    out.mkdir(parents=True, exist_ok=True)
    return out


def subset_test(split: Split, max_people: int | None, seed: int) -> dict[str, list[int]]:
    """The split's test people per scene, or a seeded random subset of ``max_people`` of them."""
    keys = list(split.test)
    if max_people is not None and len(keys) > max_people:
        order = np.random.default_rng(seed).permutation(len(keys))[:max_people]
        keys = sorted(keys[i] for i in order)
    out: dict[str, list[int]] = {}
    for scene, pid in keys:
        out.setdefault(scene, []).append(pid)
    return out


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block with ``torch.set_num_threads(n)``, restoring the previous count."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def network_policy(checkpoint: Path, name: str, notes: dict | None = None) -> Policy:
    """The checkpoint's network as a policy (``load_policy``).

    If the fast inference path (folded batch norm) cannot be built for this model, the network
    runs as trained instead (same outputs, slower); ``notes["inference"]`` records which.
    """
    from deepmotion.models.checkpoint import load_checkpoint, load_policy
    from deepmotion.models.policy import NetworkPolicy

    try:
        policy = load_policy(checkpoint, name=name)
        mode = "fast"
    except (RuntimeError, ValueError) as err:
        model, _ = load_checkpoint(checkpoint)
        policy = NetworkPolicy(model, name, fast=False)
        mode = f"plain (fast inference failed: {err})"
    if notes is not None:
        notes["inference"] = mode
    return policy


def evaluate_rows(
    policies: Sequence[tuple[str, Policy, SimConfig]],
    scenes: Sequence[Scene],
    people: Split | dict[str, list[int]],
    *,
    seed: int,
    n_resamples: int,
    advance: Callable[[str], None] | None = None,
) -> dict[str, Evaluation]:
    """Evaluate each ``(key, policy, sim_config)`` on the same people."""
    out = {}
    for key, policy, sim in policies:
        out[key] = evaluate_policy(
            policy, scenes, people, sim, key=key, seed=seed, n_resamples=n_resamples
        )
        if advance is not None:
            advance(key)
    return out


def figure_people(evaluations: dict[str, Evaluation], n: int, seed: int) -> list[tuple[str, int]]:
    """A seeded pick of ``n`` test people with tracks of at least 10 steps (else any)."""
    records = next(iter(evaluations.values())).records
    long = [(r.scene, r.person_id) for r in records if len(r.human_xy_m) >= 10]
    pool = long if len(long) >= n else [(r.scene, r.person_id) for r in records]
    order = np.random.default_rng(seed).permutation(len(pool))[:n]
    return sorted(pool[i] for i in order)


def write_figures(
    out_dir: Path,
    scenes: Sequence[Scene],
    evaluations: dict[str, Evaluation],
    runs: dict[str, Path],
    config: ReproduceConfig,
) -> list[Path]:
    from deepmotion.report.figures import plot_paths, plot_scan, plot_training_curves

    by_name = {s.name: s for s in scenes}
    people = figure_people(evaluations, config.n_figure_people, config.seed)
    shown = {k: e.records for k, e in evaluations.items() if k != SHORT_RANGE_KEY}
    written = [plot_paths(by_name, shown, people, out_dir / "figures" / "paths.png")]
    scene_name, pid = people[0]
    scene = by_name[scene_name]
    written.append(
        plot_scan(
            scene,
            pid,
            out_dir / "figures" / "scan.png",
            step=len(scene.track(pid)) // 2,
            range_m=config.lidar_range_m,
        )
    )
    metrics = {k: d / "metrics.json" for k, d in runs.items() if (d / "metrics.json").is_file()}
    curves = plot_training_curves(metrics, out_dir / "figures" / "training_curves.png")
    if curves is not None:
        written.append(curves)
    return written


def run_reproduce(
    scenes: Sequence[Scene],
    out_dir: str | Path,
    config: ReproduceConfig | None = None,
    *,
    data_folders: Sequence[str | Path] = (),
    progress: bool = True,
) -> dict:
    """Train, evaluate and report (see the module docstring); returns the results object.

    ``out_dir`` must have been checked with :func:`check_out_dir` by the caller.
    """
    from deepmotion.training.train import TrainConfig, train_run

    config = config or ReproduceConfig()
    out = Path(out_dir)
    scenes = list(scenes)
    split = split_people(scenes, seed=config.seed)
    split.save(out / "split.json")
    test = subset_test(split, config.max_test_people, config.seed)
    sim30 = SimConfig(lidar_range_m=config.lidar_range_m, max_steps=config.max_steps)
    sim6 = SimConfig(lidar_range_m=config.short_lidar_range_m, max_steps=config.max_steps)

    n_rows = len(LEARNED) + len(BASELINES) + 1
    bar = tqdm(total=len(LEARNED) + n_rows + 1, desc="reproduce", unit="task", disable=not progress)

    def advance(what: str) -> None:
        bar.set_postfix_str(what)
        bar.update(1)

    runs: dict[str, Path] = {}
    checkpoints: dict[str, Path] = {}
    train_seconds: dict[str, float] = {}
    training: dict[str, dict] = {}
    for method in LEARNED:
        bar.set_postfix_str(f"training {method}")
        fields: dict = {"method": method, "seed": config.seed}
        if config.epochs is not None:
            fields["epochs"] = config.epochs
        if config.max_people is not None:
            fields["max_people"] = config.max_people
        run_dir = out / "runs" / method
        t0 = time.perf_counter()
        budget_s = None
        if config.train_minutes:
            budget_s = 60.0 * config.train_minutes * BUDGET_SHARE[method]

        def stop_if_over(epoch: int, row: dict, t0: float = t0, budget_s=budget_s) -> None:
            used = time.perf_counter() - t0
            if budget_s is not None and used + float(row.get("time_s", 0.0)) > budget_s:
                raise _BudgetReached(epoch)

        try:
            checkpoints[method] = Path(
                train_run(
                    TrainConfig(**fields),
                    scenes,
                    run_dir,
                    split=split,
                    progress=False,
                    on_epoch_end=stop_if_over,
                )
            )
            stopped = "training finished"
        except _BudgetReached as stop:
            checkpoints[method] = run_dir / "best.pt"
            stopped = f"time budget ({budget_s:.0f} s) reached after epoch {stop.args[0]}"
        train_seconds[method] = round(time.perf_counter() - t0, 1)
        training[method] = {"stopped": stopped, "train_seconds": train_seconds[method]}
        network_policy(checkpoints[method], method, training[method])  # fail early, not later
        metrics_file = run_dir / "metrics.json"
        if metrics_file.is_file():
            trained = json.loads(metrics_file.read_text())
            training[method].update(
                epochs=len(trained.get("epochs", [])), best_epoch=trained.get("best_epoch")
            )
        runs[method] = run_dir
        advance(f"trained {method}")

    speed = mean_speed_of_people(scenes, list(split.train))
    policies: list[tuple[str, Policy, SimConfig]] = [
        (m, network_policy(checkpoints[m], m), sim30) for m in LEARNED
    ]
    policies += [(k, make_baseline(k, train_speed_mps=speed), sim30) for k in BASELINES]
    # The same trained LSTM, reloaded (fresh recurrent state), with a short-range LiDAR.
    policies.append(
        (SHORT_RANGE_KEY, network_policy(checkpoints["deepmotion_lstm"], SHORT_RANGE_KEY), sim6)
    )

    with torch_threads(config.eval_threads):
        evaluations = evaluate_rows(
            policies,
            scenes,
            test,
            seed=config.seed,
            n_resamples=config.n_resamples,
            advance=advance,
        )
    methods = {k: e.summary for k, e in evaluations.items()}
    for method, seconds in train_seconds.items():
        methods[method]["train_seconds"] = seconds
    methods[SHORT_RANGE_KEY]["lidar_range_m"] = config.short_lidar_range_m
    results = build_results(
        methods,
        config={
            "command": "reproduce",
            "version": __version__,
            "reproduce": dataclasses.asdict(config),
            "sim": dataclasses.asdict(sim30),
            "short_range_sim": dataclasses.asdict(sim6),
            "straight_line_speed_mps": speed,
            "data": [str(f) for f in data_folders],
            "scenes": [s.name for s in scenes],
            "test_people": test,
            "training": training,
        },
        split=split.to_json(),
    )
    write_results(out, results, title="deepmotion reproduce: Table I", paper=True)
    write_episodes(out, {k: e.records for k, e in evaluations.items()})
    write_figures(out, scenes, evaluations, runs, config)
    advance("figures")
    bar.close()
    return results
