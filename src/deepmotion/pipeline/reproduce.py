"""The whole experiment of the paper's Table I: train the networks, evaluate every row, report.

``run_reproduce`` trains ``deepmotion_lstm``, ``deepmotion_conv``, ``grp`` and ``emp`` on one
shared, seeded split (:func:`deepmotion.training.train.train_run`) and our ``deepmotion_plus``
on the same split (:func:`deepmotion.training.plus_train.train_plus`), evaluates them and the
non-learned rows on the split's test people with a 30 m LiDAR, evaluates ``deepmotion_plus``
and ``deepmotion_lstm`` again with a short-range LiDAR without retraining (rows
``deepmotion_plus@6m`` and ``deepmotion_lstm@6m`` for the default 6 m) and every network again
with a LiDAR that sees the static map only (rows ``METHOD@blind``: the same checkpoint, people
left out of the scans, contacts still counted against them), adds the paired differences to
``straight_line`` and the interaction subset to every row
(:mod:`deepmotion.evaluation.comparison`), and writes ``results.json``, ``results.md``,
``split.json``, ``episodes.json``, ``report.html`` and ``figures/`` into the output folder.

That is the default protocol (:func:`run_reproduce`: a seeded 2/3 - 1/3 split of the people
pooled over the scenes); :func:`run_split` runs the same on any :class:`Split`, which the
cross-scene protocols (:mod:`deepmotion.pipeline.cross_scene`: train on some scenes, test on
others; leave one scene out) use. ``results.json``'s ``config.protocol`` records which scenes
were trained and tested on. ``ReproduceConfig.networks`` limits the networks trained.

Output folder layout::

    OUT/results.json  results.md  split.json  episodes.json (per-episode figures)
    OUT/report.html   (one self-contained page: table, episode viewer, plots; opens offline)
    OUT/runs/METHOD/  (each training run: best checkpoint, split.json, metrics.json, curve)
    OUT/figures/paths.png  scan.png  training_curves.png
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tqdm import tqdm

from deepmotion import __version__
from deepmotion.data.scene import Scene, pooled_mean_speed_mps
from deepmotion.data.split import Split
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.baselines import BASELINES, baseline_method
from deepmotion.evaluation.comparison import add_comparisons
from deepmotion.evaluation.results import (
    build_results,
    detour_record,
    row_rank,
    write_episodes,
    write_results,
)
from deepmotion.evaluation.rows import SHORT_RANGE_M, Row, method_rows
from deepmotion.evaluation.runner import ClosedLoop, EpisodeSource, Evaluation, evaluate
from deepmotion.models.names import PLUS
from deepmotion.pipeline.evaluate import crowd_record, route_note
from deepmotion.pipeline.executor import Executor, LocalExecutor, Task, start_order
from deepmotion.pipeline.names import DEFAULT_SEED, LEARNED
from deepmotion.pipeline.plan import Fold, pooled_fold
from deepmotion.pipeline.policies import network_policy
from deepmotion.pipeline.resume import clear_run, resume_mode, running_runs
from deepmotion.report.html import write_report
from deepmotion.simulator.config import CROWD_MODES, SimConfig
from deepmotion.training.run_folder import torch_threads
from deepmotion.training.trainers import train, trained_methods, trainer_for

if TYPE_CHECKING:
    from deepmotion.models.plus import PlusConfig
    from deepmotion.training.plus_train import PlusTrainConfig

# LEARNED (pipeline.names) are trained in this order (the paper's four first, as before);
# every one gets an @blind row.
# Share of the optional training time budget each network gets: deepmotion_plus a quarter, the
# paper's networks the other three quarters in their former proportions (the LSTM half of
# those, the others a sixth each).
BUDGET_SHARE = {
    "deepmotion_lstm": 3 / 8,
    "deepmotion_conv": 1 / 8,
    "grp": 1 / 8,
    "emp": 1 / 8,
    PLUS: 1 / 4,
}
# A network not listed above (another registered trainer's) gets an eighth.
DEFAULT_SHARE = 1 / 8


@dataclass(frozen=True)
class ReproduceConfig:
    """Settings of one reproduction. Lengths in metres.

    ``epochs`` None keeps the training defaults of the paper networks (``TrainConfig``);
    ``plus_round_epochs`` None keeps ``deepmotion_plus``'s (``PlusTrainConfig.round_epochs``:
    the epochs of round 0, then of each rollout round); ``max_people`` limits the people trained
    on per run and ``max_test_people`` the test people evaluated (None: all).
    ``train_minutes`` is an optional wall-clock budget for all five trainings together (None, the
    default: none), shared out by :data:`BUDGET_SHARE`; a run stops after the epoch (round, for
    ``deepmotion_plus``) at which its next one (estimated as long as its last) would overrun its
    share, and keeps its best checkpoint so far. With a budget the number of epochs depends on the machine's speed
    (results.json records it), so the default has none: the same command and seed give the same
    numbers. ``quick_config()`` gives the few-epochs, few-people settings of the tests and demo.
    ``networks`` are the networks trained and tabled (default: all of :data:`LEARNED`, in that
    order; a subset shares the time budget in the same proportions), for runs that need only
    some of them (several folds of the cross-scene protocols, smoke tests).
    """

    seed: int = DEFAULT_SEED
    epochs: int | None = None
    plus_round_epochs: tuple[int, ...] | None = None
    max_people: int | None = None
    max_test_people: int | None = None
    lidar_range_m: float = SimConfig.lidar_range_m
    short_lidar_range_m: float = SHORT_RANGE_M
    max_steps: int = SimConfig.max_steps  # episode step limit; lower only for smoke tests
    # Optional wall-clock cap (minutes) for slow machines; None keeps runs exactly repeatable.
    train_minutes: float | None = None
    # torch threads while evaluating: 1, since small per-step batches gain nothing from more and
    # a second thread on a shared CPU makes every forward pass many times slower.
    eval_threads: int = 1
    n_resamples: int = 2000
    n_figure_people: int = 6
    quick: bool = False
    networks: tuple[str, ...] = LEARNED
    # The worlds every row is evaluated in, one table each: "replay" (the recorded people)
    # and/or the simulated crowds that make way, "reactive" (social force), "power_law" (with
    # the time-to-collision term), "orca". The first (in CROWD_MODES order: replay first) is
    # results.json's "methods", each other one's table is under its name.
    crowds: tuple[str, ...] = ("replay",)
    # True: every row is evaluated with the robot routed on the static map (SimConfig.route);
    # the trainings are the same either way.
    route: bool = False
    # deepmotion_plus on many scenes (PlusTrainConfig): per scene a budget of recorded steps
    # drawn by difficulty, and per rollout round a draw of its training people (None: all).
    plus_recorded_per_scene: int | None = None
    plus_rollout_people_per_scene: int | None = None
    # deepmotion_plus's model settings other than PlusConfig's defaults: (name, value) pairs.
    plus_model: tuple[tuple[str, Any], ...] = ()
    # deepmotion_plus's trainer settings other than PlusTrainConfig's defaults (name, value).
    plus_train: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        networks = tuple(str(m) for m in self.networks)
        learned = trained_methods()
        unknown = [m for m in networks if m not in learned]
        if unknown or not networks or len(set(networks)) != len(networks):
            raise DeepMotionError(
                f"networks must be one or more of {', '.join(learned)}, each once; got "
                f"{' '.join(networks) or 'none'}"
            )
        object.__setattr__(self, "networks", tuple(m for m in learned if m in networks))
        crowds = tuple(str(c) for c in self.crowds)
        if (
            not crowds
            or any(c not in CROWD_MODES for c in crowds)
            or len(set(crowds)) != len(crowds)
        ):
            raise DeepMotionError(
                f"crowds must be one or more of {', '.join(CROWD_MODES)}, each once (a table "
                f"each); got {' '.join(crowds) or 'none'}"
            )
        object.__setattr__(self, "crowds", tuple(c for c in CROWD_MODES if c in crowds))
        if self.plus_round_epochs is not None:
            object.__setattr__(
                self, "plus_round_epochs", tuple(int(e) for e in self.plus_round_epochs)
            )
        for name in ("plus_model", "plus_train"):
            pairs = tuple((str(k), v) for k, v in dict(getattr(self, name)).items())
            object.__setattr__(self, name, pairs)
        self.plus_model_config()  # unknown or bad settings: one error now

    def sim(self, crowd: str | None = None) -> SimConfig:
        """The simulator settings of the table's own rows in ``crowd`` (default: the first of
        ``crowds``); every variant row's are those of its Row (:meth:`Row.sim`)."""
        return SimConfig(
            lidar_range_m=self.lidar_range_m,
            max_steps=self.max_steps,
            crowd=crowd or self.crowds[0],
            route=self.route,
        )

    def plus_decision(self) -> tuple[tuple[str, Any], ...]:
        """The decision settings among ``plus_model``: applied when deepmotion_plus's rows
        are evaluated, also to a checkpoint trained before (``--resume``)."""
        from deepmotion.training.plus_trainer import decision_settings

        return decision_settings(self.plus_model)

    def plus_model_config(self) -> PlusConfig | None:
        """deepmotion_plus's model settings (None: the defaults, PlusConfig())."""
        from deepmotion.training.plus_trainer import plus_model_config

        return plus_model_config(self.plus_model)

    @classmethod
    def quick_config(cls, seed: int = 0) -> ReproduceConfig:
        """1 epoch per paper network and two short rounds (3 and 2 epochs) of deepmotion_plus,
        on 24 training people; 12 test people."""
        return cls(
            seed=seed,
            epochs=1,
            plus_round_epochs=(3, 2),
            max_people=24,
            max_test_people=12,
            n_resamples=500,
            quick=True,
        )


@dataclass
class TrainedRun:
    """One network trained for the table: where its files are and how its training went."""

    method: str
    run_dir: Path
    train_seconds: float
    notes: dict[str, Any] = field(default_factory=dict)

    @property
    def checkpoint(self) -> Path:
        return self.run_dir / "best.pt"


class TimeBudget:
    """An epoch callback that stops a run when its next epoch would overrun ``budget_s``."""

    def __init__(self, budget_s: float):
        self.budget_s = budget_s
        self.start = time.perf_counter()
        self.stopped_after: int | None = None

    def __call__(self, epoch: int, row: dict[str, Any]) -> bool:
        used = time.perf_counter() - self.start
        if used + float(row.get("time_s", 0.0)) > self.budget_s:
            self.stopped_after = epoch
            return False
        return True


# Relative training seconds of the networks on the same people (measured: `reproduce --jobs 2`
# on ETH, seed 0, over deepmotion_lstm's 316 s). The trainings are started in the order that
# lets the workers finish together (pipeline.executor.start_order).
TRAIN_COST = {
    PLUS: 1.3,
    "grp": 1.25,
    "deepmotion_conv": 1.07,
    "deepmotion_lstm": 1.0,
    "emp": 0.47,
}
DEFAULT_COST = 1.0  # a network not listed (another registered trainer's)


@dataclass(frozen=True)
class TrainingJob:
    """One network to train for a table: the task's arguments, named ``label`` in progress
    notes, with its estimated cost (:data:`TRAIN_COST` times the recorded frames it trains on)."""

    label: str
    method: str
    run_dir: Path
    cost: float
    task: Task


def training_jobs(
    scenes: Sequence[Scene],
    split: Split,
    out: Path,
    config: ReproduceConfig,
    *,
    resume: bool = False,
    label_prefix: str = "",
) -> list[TrainingJob]:
    """A job per network of ``config.networks`` (in that order), trained on ``split`` into
    ``out/runs/METHOD``. With ``resume``, a finished run is kept and an interrupted one goes
    on from its ``last.pt`` (:func:`deepmotion.pipeline.resume.resume_mode`)."""
    shares = sum(BUDGET_SHARE.get(m, DEFAULT_SHARE) for m in config.networks)
    by_name = {s.name: s for s in scenes}
    frames = sum(len(by_name[name].track(pid)) for name, pid in split.train)
    jobs = []
    for method in config.networks:
        budget_s = None
        if config.train_minutes:
            budget_s = (
                60.0 * config.train_minutes * BUDGET_SHARE.get(method, DEFAULT_SHARE) / shares
            )
        run_dir = out / "runs" / method
        expected = trainer_for(method).config(method, config).to_json()
        mode = resume_mode(method, run_dir, expected) if resume else "new"
        label = f"{label_prefix}{method}"
        task = Task(
            f"train {label}",
            train_task,
            (method, list(scenes), split, run_dir, config, budget_s, mode),
        )
        cost = TRAIN_COST.get(method, DEFAULT_COST) * frames
        jobs.append(TrainingJob(label, method, run_dir, cost, task))
    return jobs


def run_training_jobs(
    jobs: Sequence[TrainingJob],
    advance: Callable[..., None],
    executor: Executor | None = None,
) -> list[TrainedRun]:
    """Run ``jobs`` on ``executor`` (default: in this process) in the order that should let its
    workers finish together (:func:`~deepmotion.pipeline.executor.start_order` of their costs;
    each result is the same whichever order they run in); their trained runs in ``jobs``'
    order. A checkpoint that cannot be loaded fails here, before anything is evaluated."""
    executor = executor or LocalExecutor(1)
    order = start_order([job.cost for job in jobs], getattr(executor, "jobs", None))
    runs = {jobs[i].label: jobs[i].run_dir for i in order}
    done = executor.run(
        [jobs[i].task for i in order],
        on_done=lambda k, task, _: advance(f"trained {jobs[order[k]].label}"),
        poll=lambda: advance_note(advance, running_runs(runs)),
    )
    results: list[TrainedRun | None] = [None] * len(jobs)
    for i, (seconds, notes) in zip(order, done, strict=True):
        job = jobs[i]
        run = TrainedRun(job.method, job.run_dir, seconds, notes)
        network_policy(run.checkpoint, job.method, run.notes)  # fail early, not after the others
        results[i] = run
    return [run for run in results if run is not None]


def train_networks(
    scenes: Sequence[Scene],
    split: Split,
    out: Path,
    config: ReproduceConfig,
    advance: Callable[..., None],
    *,
    executor: Executor | None = None,
    resume: bool = False,
) -> dict[str, TrainedRun]:
    """Train every network of ``config.networks`` on ``split`` into ``out/runs/METHOD``, one
    task each (:func:`train_task`, see :func:`run_training_jobs` for the order) on ``executor`` (default: in this
    process); see :func:`training_jobs` for ``resume``."""
    jobs = training_jobs(scenes, split, out, config, resume=resume)
    return {run.method: run for run in run_training_jobs(jobs, advance, executor)}


def advance_note(advance: Callable[..., None], note: str | None) -> None:
    """Show ``note`` (which runs are at which epoch) beside the bar, without a step."""
    if note:
        advance(note, 0)


def train_task(
    method: str,
    scenes: list[Scene],
    split: Split,
    run_dir: Path,
    config: ReproduceConfig,
    budget_s: float | None,
    mode: str = "new",
) -> tuple[float, dict[str, Any]]:
    """Train ``method`` into ``run_dir`` (``mode``: "new", "resume" from last.pt, "done": kept
    as it is, or "restart": the run's files removed first); its training seconds and notes."""
    trainer = trainer_for(method)
    budget = None if budget_s is None else TimeBudget(budget_s)
    t0 = time.perf_counter()
    if mode == "restart":
        clear_run(run_dir)
    if mode != "done":
        train(
            method,
            trainer.config(method, config),
            list(scenes),
            run_dir,
            split=split,
            model_config=trainer.model_config(method, config),
            progress=False,
            resume=mode == "resume",
            on_unit_end=budget,
        )
    seconds = round(time.perf_counter() - t0, 1)
    unit = trainer.unit
    notes: dict[str, Any] = {
        "stopped": "training finished"
        if budget is None or budget.stopped_after is None
        else f"time budget ({budget.budget_s:.0f} s) reached after {unit} {budget.stopped_after}"
    }
    metrics_file = run_dir / "metrics.json"
    if metrics_file.is_file():
        metrics = json.loads(metrics_file.read_text())
        if mode in ("done", "resume"):
            seconds = round(float(metrics.get("train_time_s", seconds)), 1)
        # Every trainer's metrics.json holds its rows under "<unit>s" and "best_<unit>".
        notes[f"{unit}s"] = len(metrics.get(f"{unit}s", []))
        notes[f"best_{unit}"] = metrics.get(f"best_{unit}")
    notes["train_seconds"] = seconds
    return seconds, notes


def plus_config(config: ReproduceConfig) -> PlusTrainConfig:
    """The settings ``deepmotion_plus`` is trained with in a run of ``config``."""
    return trainer_for(PLUS).config(PLUS, config)


@dataclass(frozen=True)
class RowSource:
    """What a row runs, as plain values a task can carry to another process: a network's
    checkpoint (``checkpoint``) or a baseline (``baseline``, ``train_speed_mps``)."""

    key: str
    checkpoint: Path | None = None
    baseline: str | None = None
    train_speed_mps: float | None = None
    detour: bool = True  # False: deepmotion_plus's network alone (deepmotion.models.detour)
    # deepmotion_plus's decision settings other than its checkpoint's: (name, value) pairs
    decision: tuple[tuple[str, Any], ...] = ()

    def build(self) -> EpisodeSource:
        """The row's method (a network loads its checkpoint afresh: a fresh recurrent state)."""
        if self.checkpoint is not None:
            policy = network_policy(
                self.checkpoint, self.key, detour=self.detour, decision=dict(self.decision)
            )
            return ClosedLoop(policy)
        return baseline_method(str(self.baseline), train_speed_mps=self.train_speed_mps)


def table_rows(
    trained: dict[str, TrainedRun],
    train_speed_mps: float,
    sim: SimConfig,
    short_range_m: float = SHORT_RANGE_M,
    decisions: dict[str, tuple[tuple[str, Any], ...]] | None = None,
) -> list[tuple[Row, RowSource, SimConfig]]:
    """Every row of the table as ``(row, what it runs, simulator settings)``, in table order:
    each network and its variant rows (:func:`deepmotion.evaluation.rows.method_rows`: the
    short-range LiDAR of ``short_range_m``, people-blind, without the detour), then the
    baselines; ``sim`` is the table's simulator settings. ``decisions``: a network's decision
    settings for every one of its rows (its trainer's ``decision``; none by default)."""
    rows: list[tuple[Row, RowSource, SimConfig]] = []
    for m, run in trained.items():
        own = (decisions or {}).get(m, ())
        rows += [
            (
                row,
                RowSource(row.key, checkpoint=run.checkpoint, detour=row.detour, decision=own),
                row.sim(sim),
            )
            for row in method_rows(m, short_range_m)
        ]
    rows += [
        (Row(k), RowSource(k, baseline=k, train_speed_mps=train_speed_mps), sim) for k in BASELINES
    ]
    return sorted(rows, key=lambda row: row_rank(row[0].key))


def evaluate_task(
    source: RowSource,
    scenes: list[Scene],
    people: Split | dict[str, list[int]],
    sim: SimConfig,
    seed: int,
    n_resamples: int,
    threads: int = 1,
    trace: bool = False,
) -> Evaluation:
    """Evaluate one row (a task: every argument plain and picklable); ``trace``: keep the
    episodes' traces, for the report."""
    with torch_threads(threads):
        return evaluate(
            source.build(),
            scenes,
            people,
            sim,
            key=source.key,
            seed=seed,
            n_resamples=n_resamples,
            trace=trace,
        )


def evaluate_rows(
    rows: Sequence[tuple[Row, RowSource, SimConfig]],
    scenes: Sequence[Scene],
    people: Split | dict[str, list[int]],
    *,
    seed: int,
    n_resamples: int,
    advance: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    threads: int = 1,
    trace: bool = False,
) -> dict[str, Evaluation]:
    """Evaluate each ``(row, source, sim_config)`` on the same people, one task per row on
    ``executor`` (default: in this process); the evaluations by row key; ``trace``: keep the
    traces (for a report)."""
    tasks = [
        Task(
            f"evaluate {row.key}",
            evaluate_task,
            (source, list(scenes), people, sim, seed, n_resamples, threads, trace),
        )
        for row, source, sim in rows
    ]
    executor = executor or LocalExecutor(1)
    done = executor.run(
        tasks, on_done=None if advance is None else lambda i, task, _: advance(rows[i][0].key)
    )
    return {row.key: ev for (row, _, _), ev in zip(rows, done, strict=True)}


ETH_SCENES = ("seq_eth", "seq_hotel")


def is_eth(scenes: Sequence[Scene]) -> bool:
    """Whether the run is on the paper's data (the ETH BIWI sequences, both, and only them):
    only then does results.md set the paper's Table I beside ours."""
    return sorted(s.name for s in scenes) == sorted(ETH_SCENES)


def reproduce_title(
    config: ReproduceConfig, scenes: Sequence[Scene], command: str = "reproduce"
) -> str:
    """The title of results.md and report.html, naming the ``command`` that ran (``reproduce``
    or ``demo``): "Table I" only on the paper's data."""
    names = ", ".join(sorted(s.name for s in scenes))
    what = "Table I on ETH BIWI" if is_eth(scenes) else f"every method on {names}"
    quick = " (quick: 1-epoch networks, few people)" if config.quick else ""
    return f"deepmotion {command}: {what}{quick}{route_note(config.route)}"


def write_figures(
    out_dir: Path,
    scenes: Sequence[Scene],
    evaluations: dict[str, Evaluation],
    trained: dict[str, TrainedRun],
    config: ReproduceConfig,
) -> list[Path]:
    """Paths of a few test people, one LiDAR scan, and the training curves."""
    from deepmotion.report.figures import (
        pick_figure_people,
        plot_paths,
        plot_scan,
        plot_training_curves,
    )

    by_name = {s.name: s for s in scenes}
    first = next(iter(evaluations.values())).records
    people = pick_figure_people(
        first, config.n_figure_people, config.seed, dt_s=min(s.dt_s for s in scenes)
    )
    shown = {k: e.records for k, e in evaluations.items() if not Row.parse(k).is_variant}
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
    metrics = {
        m: run.run_dir / "metrics.json"
        for m, run in trained.items()
        if (run.run_dir / "metrics.json").is_file()
    }
    curves = plot_training_curves(metrics, out_dir / "figures" / "training_curves.png")
    if curves is not None:
        written.append(curves)
    return written


# The role of every scene of the default protocol: its people are split (train, test), and the
# validation people are a seeded slice of the train side.
POOLED_ROLE = "train+test"


def default_protocol(scenes: Sequence[Scene]) -> dict[str, Any]:
    """The record of the default protocol: a seeded share of the people pooled over the
    scenes, trained and tested on the same scenes (different people), every choice made on a
    seeded slice of the training people."""
    names = [s.name for s in scenes]
    return {
        "name": "pooled_split",
        "train_scenes": names,
        "test_scenes": names,
        "roles": {name: POOLED_ROLE for name in names},
    }


def cross_scene_protocol(
    train: Sequence[Scene],
    test: Sequence[Scene],
    validation: Sequence[Scene] = (),
    *,
    roles_file: str | None = None,
) -> dict[str, Any]:
    """The record of a cross-scene run: every person of ``train`` against every person of
    ``test``, every choice made on the people of ``validation`` (when given; else on a seeded
    slice of the training people); ``roles`` names each scene's role."""
    roles = {
        **{s.name: "train" for s in train},
        **{s.name: "validation" for s in validation},
        **{s.name: "test" for s in test},
    }
    record: dict[str, Any] = {
        "name": "cross_scene",
        "train_scenes": [s.name for s in train],
        "test_scenes": [s.name for s in test],
    }
    if validation:
        record["validation_scenes"] = [s.name for s in validation]
    record["roles"] = roles
    if roles_file:
        record["roles_file"] = roles_file
    return record


@dataclass
class Run:
    """One train-and-evaluate run: its results object and every row's evaluation."""

    results: dict
    evaluations: dict[str, Evaluation]
    # Every crowd mode's evaluations (``evaluations`` is the first mode's).
    by_crowd: dict[str, dict[str, Evaluation]] = field(default_factory=dict)


def run_reproduce(
    scenes: Sequence[Scene],
    out_dir: str | Path,
    config: ReproduceConfig | None = None,
    *,
    data_folders: Sequence[str | Path] = (),
    progress: bool = True,
    executor: Executor | None = None,
    resume: bool = False,
    command: str = "reproduce",
) -> dict:
    """Train, evaluate and report on a seeded 2/3 - 1/3 split of the people pooled over
    ``scenes`` (the default protocol, one pooled fold: see the module docstring); returns the
    results object. ``command`` (``reproduce`` or ``demo``) is the one the title, the progress
    bar and results.json's config name.

    ``out_dir`` must have been opened with :func:`deepmotion.pipeline.outputs.open_out_dir`.
    """
    config = config or ReproduceConfig()
    scenes = list(scenes)
    (fold,) = pooled_fold(scenes)
    return run_fold(
        fold,
        scenes,
        out_dir,
        config,
        protocol=default_protocol(scenes),
        data_folders=data_folders,
        progress=progress,
        executor=executor,
        resume=resume,
        command=command,
    ).results


def run_fold(
    fold: Fold, scenes: Sequence[Scene], out_dir: str | Path, config: ReproduceConfig, **options
) -> Run:
    """:func:`run_split` of one fold (:mod:`deepmotion.pipeline.plan`): its scenes among
    ``scenes`` and its people's split with ``config.seed``."""
    fold_scenes = fold.scenes(scenes)
    return run_split(fold_scenes, fold.split(fold_scenes, config.seed), out_dir, config, **options)


@dataclass(frozen=True)
class TablePlan:
    """What one table is made of, before anything runs: the scenes, the split and the test
    people, the simulator settings of each crowd mode (the first is the table's, the one the
    page shows) and the straight line's speed (the training people's mean, m/s)."""

    scenes: list[Scene]
    split: Split
    test: dict[str, list[int]]
    config: ReproduceConfig
    sims: dict[str, SimConfig]
    straight_line_speed_mps: float

    @classmethod
    def make(cls, scenes: Sequence[Scene], split: Split, config: ReproduceConfig) -> TablePlan:
        scenes = list(scenes)
        test = split.test_subset(config.max_test_people, config.seed)
        sims = {mode: config.sim(mode) for mode in config.crowds}
        speed = pooled_mean_speed_mps(scenes, list(split.train))
        return cls(scenes, split, test, config, sims, speed)

    @property
    def sim(self) -> SimConfig:
        return self.sims[self.config.crowds[0]]

    def n_tasks(self, train: bool) -> int:
        """The progress bar's tasks: the trainings, every row in every crowd, the figures."""
        n_rows = len(BASELINES) + sum(
            len(method_rows(m, self.config.short_lidar_range_m)) for m in self.config.networks
        )
        return (len(self.config.networks) if train else 0) + n_rows * len(self.sims) + 1


def run_split(
    scenes: Sequence[Scene],
    split: Split,
    out_dir: str | Path,
    config: ReproduceConfig,
    *,
    protocol: dict[str, Any],
    data_folders: Sequence[str | Path] | dict[str, Any] = (),
    progress: bool = True,
    title: str | None = None,
    paper: bool | None = None,
    executor: Executor | None = None,
    resume: bool = False,
    trained: dict[str, TrainedRun] | None = None,
    command: str = "reproduce",
) -> Run:
    """Train every network on ``split``'s train side (unless ``trained`` gives them, trained
    on it already), evaluate every row on its test side
    (a seeded subset of ``config.max_test_people``, if set), and write the results, the
    per-episode figures and the figures into ``out_dir``. ``protocol`` (which scenes were
    trained and tested on) is recorded in results.json's config; ``title`` is that of
    results.md and report.html (default :func:`reproduce_title`); ``paper`` adds the
    comparison with the paper's Table I to results.md (default: on the ETH sequences only).

    The steps: the plan (:class:`TablePlan`), the trainings (:func:`train_networks`), every
    row in every crowd (:func:`evaluate_crowds`), the results (:func:`crowd_tables`,
    :func:`table_results`), the files (:func:`write_outputs`)."""
    out = Path(out_dir)
    plan = TablePlan.make(scenes, split, config)
    split.save(out / "split.json")
    desc = command if protocol["name"] == "pooled_split" else f"test on {'+'.join(plan.test)}"
    bar = tqdm(total=plan.n_tasks(trained is None), desc=desc, unit="task", disable=not progress)

    def advance(what: str, steps: int = 1) -> None:
        bar.set_postfix_str(what)
        bar.update(steps)

    try:
        if trained is None:
            trained = train_networks(
                plan.scenes, split, out, config, advance, executor=executor, resume=resume
            )
        by_crowd, row_sims = evaluate_crowds(plan, trained, advance, executor)
    except BaseException:  # an interruption: the bar's line ends before the message
        bar.close()
        raise
    tables, interactions = crowd_tables(plan, trained, by_crowd)
    results = table_results(plan, trained, tables, protocol, data_folders, command)
    write_outputs(
        out,
        plan,
        results,
        by_crowd,
        interactions,
        trained,
        row_sims,
        title=title if title is not None else reproduce_title(config, plan.scenes, command),
        paper=paper if paper is not None else is_eth(plan.scenes),
    )
    advance("figures")
    bar.close()
    return Run(results, by_crowd[config.crowds[0]], by_crowd)


def evaluate_crowds(
    plan: TablePlan,
    trained: dict[str, TrainedRun],
    advance: Callable[..., None],
    executor: Executor | None,
) -> tuple[dict[str, dict[str, Evaluation]], dict[str, SimConfig]]:
    """Every row of the table in every crowd mode, on the plan's test people: the evaluations
    per crowd and row, and the first crowd's rows' simulator settings (for the report; its
    evaluations keep their traces)."""
    config = plan.config
    speed = plan.straight_line_speed_mps
    decisions = {m: trainer_for(m).decision(config) for m in trained}
    by_crowd: dict[str, dict[str, Evaluation]] = {}
    row_sims: dict[str, SimConfig] = {}
    for mode, mode_sim in plan.sims.items():
        rows = table_rows(trained, speed, mode_sim, config.short_lidar_range_m, decisions)
        if not row_sims:
            row_sims = {row.key: row_sim for row, _, row_sim in rows}
        by_crowd[mode] = evaluate_rows(
            rows,
            plan.scenes,
            plan.test,
            seed=config.seed,
            n_resamples=config.n_resamples,
            advance=advance,
            executor=executor,
            threads=config.eval_threads,
            trace=mode == config.crowds[0],  # the crowd the report shows
        )
    return by_crowd, row_sims


def crowd_tables(
    plan: TablePlan,
    trained: dict[str, TrainedRun],
    by_crowd: dict[str, dict[str, Evaluation]],
) -> tuple[dict[str, dict], dict[str, dict]]:
    """Each crowd's table (results.json's ``methods``: every row's summary, its training time,
    what its variant changes, its paired comparison with ``straight_line``) and the episodes'
    interaction flags per crowd."""
    config = plan.config
    tables, interactions = {}, {}
    for mode, evals in by_crowd.items():
        methods = {k: e.summary for k, e in evals.items()}
        for method, run in trained.items():
            methods[method]["train_seconds"] = run.train_seconds
        for method in trained:  # what each variant row changes
            for row in method_rows(method, config.short_lidar_range_m)[1:]:
                methods[row.key].update(row.record())
        interactions[mode] = add_comparisons(
            methods,
            {k: e.records for k, e in evals.items()},
            plan.scenes,
            seed=config.seed,
            n_resamples=config.n_resamples,
        )
        tables[mode] = methods
    return tables, interactions


def table_results(
    plan: TablePlan,
    trained: dict[str, TrainedRun],
    tables: dict[str, dict],
    protocol: dict[str, Any],
    data_folders: Sequence[str | Path] | dict[str, Any],
    command: str,
) -> dict:
    """The results object: the first crowd's table, each other crowd's, what made them."""
    config, sim = plan.config, plan.sim
    methods = tables[config.crowds[0]]
    data = dict(data_folders) if isinstance(data_folders, dict) else [str(f) for f in data_folders]
    return build_results(
        methods,
        config={
            "command": command,
            "version": __version__,
            "reproduce": dataclasses.asdict(config),
            "protocol": protocol,
            "sim": dataclasses.asdict(sim),
            "short_range_sim": dataclasses.asdict(
                dataclasses.replace(sim, lidar_range_m=config.short_lidar_range_m)
            ),
            "blind_sim": dataclasses.asdict(dataclasses.replace(sim, lidar_sees_people=False)),
            "straight_line_speed_mps": plan.straight_line_speed_mps,
            # deepmotion_plus's decision settings at evaluation (its checkpoint's otherwise)
            "plus_decision": dict(config.plus_decision()),
            "data": data,
            "scenes": [s.name for s in plan.scenes],
            "test_people": plan.test,
            "training": {m: run.notes for m, run in trained.items()},
            **crowd_record(*plan.sims.values()),
            **detour_record(list(methods)),
        },
        split=plan.split.to_json(),
        crowds={c: (tables[c], dataclasses.asdict(plan.sims[c])) for c in config.crowds[1:]},
    )


def write_outputs(
    out: Path,
    plan: TablePlan,
    results: dict,
    by_crowd: dict[str, dict[str, Evaluation]],
    interactions: dict[str, dict],
    trained: dict[str, TrainedRun],
    row_sims: dict[str, SimConfig],
    *,
    title: str,
    paper: bool,
) -> None:
    """results.json and .md, each crowd's episodes file, the figures and report.html."""
    config = plan.config
    first = config.crowds[0]
    evaluations = by_crowd[first]
    records = {k: e.records for k, e in evaluations.items()}
    write_results(out, results, title=title, paper=paper)
    episodes_file = write_episodes(out, records, interactions[first])
    for mode in config.crowds[1:]:
        write_episodes(
            out,
            {k: e.records for k, e in by_crowd[mode].items()},
            interactions[mode],
            name=f"episodes_{mode}.json",
        )
    write_figures(out, plan.scenes, evaluations, trained, config)
    write_report(
        out,
        results,
        records,
        json.loads(episodes_file.read_text()),
        plan.scenes,
        row_sims,
        title=title,
        traces={k: e.traces for k, e in evaluations.items()},
    )
