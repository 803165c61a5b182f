"""Training of ``deepmotion_plus``: imitation on recorded and perturbed states, then rounds of
aggregation of the policy's own closed-loop states (DAgger with the recording as the expert).

Round 0 trains on the recorded steps of the training people and ``perturbed_copies`` displaced
copies of each (:mod:`deepmotion.training.plus_data`). Each later round first drives the
current policy through the replay simulator on the training people, adds the states it reached
(labelled with a recovery onto the person's path, and their perception labels), then trains on
everything so far. After every round the policy is run in closed loop on the validation people
(a seeded slice of the TRAINING people, or the people of the validation scenes when the split
has them) and the round with the best validation score is kept
as ``best.pt``: ``10 * (1 - goal rate) + mean distance to the person's path (m) + contacts per
episode``.

Loss per state, weighted (``1 + near_weight`` when a person is within ``near_gap_m``, ``1 +
turn_weight`` when the label turns ``turn_deg`` or more away from the goal bearing):
cross-entropy of the heading against a circular Gaussian (``sigma_bins``) + ``speed_weight``
times the squared speed error + ``perception_weight`` times the perception loss: the binary
cross-entropy of "this pooled beam's return is a person" plus the absolute error of that
person's velocity (m/s, on person beams only), both per beam, beams within
``perception_near_m`` counting ``1 + perception_near_weight`` times. Adam.

Outputs in ``out_dir``: ``best.pt``, ``split.json``, ``metrics.json`` (per round: samples,
losses, validation figures, time), ``training_curve.png``, and ``last.pt`` with
``rollouts_ROUND.npz`` to resume an interrupted run (:mod:`deepmotion.training.plus_state`;
the rollout files are removed when the run finishes); written atomically. Seeded: the same
seed gives the same weights, resumed or not.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from deepmotion.data.scene import Scene, scene_folders
from deepmotion.data.split import Split
from deepmotion.errors import DeepMotionError
from deepmotion.io import write_json
from deepmotion.models.checkpoint import (
    SCENE_FOLDERS,
    checkpoint_payload,
    model_from_payload,
    save_checkpoint,
)
from deepmotion.models.fast import flush_denormals
from deepmotion.models.known_map import with_known_map
from deepmotion.models.names import PLUS
from deepmotion.models.plus import PlusConfig, PlusNet, min_pool
from deepmotion.models.policy import NetworkPolicy
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.drive import drive
from deepmotion.simulator.encoding import N_BINS
from deepmotion.training.contract import SavedState
from deepmotion.training.data import slice_people, streams, torch_seed
from deepmotion.training.loss import gaussian_direction_target
from deepmotion.training.plus_data import (
    LabelConfig,
    PlusSamples,
    RolloutRecorder,
    Steps,
    concatenate,
    mirrored,
    perceived,
    perturbed_samples,
    recorded_samples,
    rollout_samples,
    sample_steps,
    step_difficulty,
)
from deepmotion.training.plus_state import (
    LAST_FILE,
    PlusTrainState,
    load_plus_state,
    load_rollouts,
    rollout_file,
    save_plus_state,
    save_rollouts,
)
from deepmotion.training.run_folder import train_in_folder

METHOD = PLUS


@dataclass(frozen=True)
class PlusTrainConfig:
    """How to train ``deepmotion_plus``. Lengths in metres, angles in degrees."""

    method: str = METHOD
    seed: int = 0
    round_epochs: tuple[int, ...] = (6, 3, 3)  # epochs of round 0, then of each rollout round
    perturbed_copies: int = 2
    perturb_radius_m: float = 0.5
    lookahead_steps: int = 3
    batch_size: int = 128
    lr: float = 1e-3
    weight_decay: float = 1e-5
    sigma_bins: float = 3.0
    speed_weight: float = 1.0
    perception_weight: float = 1.0
    perception_near_weight: float = 3.0  # extra weight of beams whose return is near
    perception_near_m: float = 5.0
    near_weight: float = 1.0
    near_gap_m: float = 0.5
    turn_weight: float = 1.0
    turn_deg: float = 15.0
    mirror_fraction: float = 0.0  # of each batch, seen in a mirror (plus_data.mirrored)
    # With many scenes: per scene, a budget of recorded steps drawn by difficulty (a person
    # near, a turn; plus_data.sample_steps) instead of every step, their perturbed copies made
    # of the drawn steps only; and per round a seeded draw of each scene's training people
    # for the rollouts. None: every step, every person (the ETH table's training).
    recorded_per_scene: int | None = None
    rollout_people_per_scene: int | None = None
    rollout_steps_per_episode: int = 40  # states kept per rollout episode (a seeded pick)
    rollout_max_steps: int = 150  # a rollout episode stops here (later states are of no use)
    validation_max_steps: int = 400  # the validation episodes run to the simulator's limit
    validation_fraction: float = 0.2  # of the training people, without validation scenes
    validation_people: int = 200  # with validation scenes: a seeded share of their people
    max_people: int | None = None
    lidar_range_m: float = SimConfig.lidar_range_m
    threads: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "round_epochs", tuple(int(e) for e in self.round_epochs))
        if self.method != METHOD:
            raise DeepMotionError(f"PlusTrainConfig trains {METHOD}, not {self.method!r}")
        if not self.round_epochs or min(self.round_epochs) < 0 or sum(self.round_epochs) < 1:
            raise DeepMotionError(f"round_epochs needs at least one epoch: {self.round_epochs}")
        if (
            min(self.rollout_max_steps, self.validation_max_steps, self.rollout_steps_per_episode)
            < 1
        ):
            raise DeepMotionError(f"rollout and validation step limits must be >= 1: {self}")
        if self.batch_size < 2 or self.perturbed_copies < 0 or self.threads < 1:
            raise DeepMotionError(f"batch_size >= 2, perturbed_copies >= 0, threads >= 1: {self}")
        if not 0.0 <= self.mirror_fraction <= 1.0:
            raise DeepMotionError(f"mirror_fraction must be in [0, 1]: {self}")
        if not 0.0 <= self.validation_fraction < 1.0:
            raise DeepMotionError(f"validation_fraction must be in [0, 1): {self}")
        if self.validation_people < 1:
            raise DeepMotionError(f"validation_people must be >= 1: {self}")
        for name in ("recorded_per_scene", "rollout_people_per_scene"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise DeepMotionError(f"{name} must be >= 1 (or None: all), got {value}")
        if self.max_people is not None and self.max_people < 2:
            raise DeepMotionError(f"max_people must be >= 2, got {self.max_people}")

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def label_config(self, model: PlusConfig) -> LabelConfig:
        return LabelConfig(
            history=model.history,
            lidar_range_m=self.lidar_range_m,
            radius_m=self.perturb_radius_m,
            lookahead_steps=self.lookahead_steps,
            beam_pool=model.beam_pool,
            person_radius_m=model.person_radius_m,
            collision_bins=model.n_beams,
            speed_levels_mps=model.speed_levels_mps,
            horizon_steps=model.horizon_steps,
            max_clearance_m=model.max_clearance_m,
            view_range_m=model.view_range_m,
            known_map=model.known_map,
        )


# ---------------------------------------------------------------------------- people
def _people(
    scenes: list[Scene], split: Split, config: PlusTrainConfig
) -> tuple[dict[str, list[int]], dict[str, list[int]]]:
    """Training and validation people per loaded scene (:func:`~deepmotion.training.data.
    slice_people`: a seeded slice of the split's training side, or, for a split with
    validation scenes, all its training people and a seeded share of ``validation_people``
    of its validation people)."""
    sliced = slice_people(
        split,
        seed=config.seed,
        validation_fraction=config.validation_fraction,
        max_people=config.max_people,
        validation_people=config.validation_people,
    )
    train: dict[str, list[int]] = {s.name: [] for s in scenes}
    val: dict[str, list[int]] = {s.name: [] for s in scenes}
    for side, keys in ((train, sliced.fit), (val, sliced.validation)):
        for scene, pid in keys:
            if scene in side:
                side[scene].append(int(pid))
    if not any(train.values()):
        raise DeepMotionError("no training people in the given scenes")
    return train, val


def _drawn_steps(
    scene: Scene,
    ids: list[int],
    labels: LabelConfig,
    config: PlusTrainConfig,
    sampler: np.random.Generator,
) -> Steps | None:
    """The recorded steps of ``ids`` to build states of: a draw of ``recorded_per_scene`` by
    difficulty, or None (every step)."""
    if config.recorded_per_scene is None:
        return None
    difficulty = step_difficulty(
        scene, ids, labels, near_gap_m=config.near_gap_m, turn_deg=config.turn_deg
    )
    return sample_steps(difficulty, config.recorded_per_scene, sampler)


def _rollout_people(
    train_people: dict[str, list[int]],
    config: PlusTrainConfig,
    seed: np.random.SeedSequence,
    round_index: int,
) -> dict[str, list[int]]:
    """The training people a rollout round drives: all, or per scene a draw of
    ``rollout_people_per_scene`` from a generator of its own per round (the same when resumed)."""
    cap = config.rollout_people_per_scene
    if cap is None:
        return train_people
    rng = np.random.default_rng(np.random.SeedSequence(seed.entropy, spawn_key=(round_index,)))
    return {
        name: ids
        if len(ids) <= cap
        else sorted(int(p) for p in rng.choice(ids, cap, replace=False))
        for name, ids in train_people.items()
    }


# ---------------------------------------------------------------------------- optimisation
def _weights(samples: PlusSamples, config: PlusTrainConfig) -> np.ndarray:
    rel = np.minimum(samples.direction_bin, N_BINS - samples.direction_bin)
    w = np.ones(len(samples), np.float32)
    w += config.near_weight * (samples.nearest_gap_m <= config.near_gap_m)
    w += config.turn_weight * (rel >= config.turn_deg)
    return w


def _loss(
    model: PlusNet, batch: dict[str, torch.Tensor], config: PlusTrainConfig
) -> tuple[torch.Tensor, dict[str, float]]:
    logits, speed, person_logit, person_velocity = model.heads(
        batch["scans"], batch["velocities"], batch["distance"]
    )
    target = gaussian_direction_target(batch["direction"], config.sigma_bins)
    direction = -(target * torch.log_softmax(logits, dim=-1)).sum(dim=-1)
    speed_err = (speed - batch["speed"]) ** 2
    pooled = min_pool(batch["scans"][:, 0], model.config.beam_pool)
    beam_w = 1.0 + config.perception_near_weight * (pooled < config.perception_near_m).float()
    person = batch["person"]
    seen = (
        F.binary_cross_entropy_with_logits(person_logit, person, reduction="none") * beam_w
    ).mean(dim=1)
    velocity_err = (person_velocity - batch["person_velocity"]).abs().sum(dim=-1)
    moving = (velocity_err * person * beam_w).sum(dim=1) / (person * beam_w).sum(dim=1).clamp(
        min=1.0
    )
    perception = seen + moving
    w = batch["weight"]
    per_state = direction + config.speed_weight * speed_err + config.perception_weight * perception
    loss = (w * per_state).sum() / w.sum()
    parts = {
        "direction": float((w * direction).detach().sum() / w.sum()),
        "speed": float((w * speed_err).detach().sum() / w.sum()),
        "perception": float((w * perception).detach().sum() / w.sum()),
    }
    return loss, parts


def _tensors(batch: PlusSamples, weights: np.ndarray) -> dict[str, torch.Tensor]:
    return {
        "scans": torch.from_numpy(batch.scans_m),
        "velocities": torch.from_numpy(batch.velocities_mps),
        "distance": torch.from_numpy(batch.goal_distance_m),
        "direction": torch.from_numpy(batch.direction_bin),
        "speed": torch.from_numpy(batch.speed_mps),
        "person": torch.from_numpy(batch.person.astype(np.float32)),
        "person_velocity": torch.from_numpy(batch.person_velocity_mps),
        "weight": torch.from_numpy(weights),
    }


def _batch(
    samples: PlusSamples,
    rows: np.ndarray,
    config: PlusTrainConfig,
    beam_pool: int,
    rng: np.random.Generator,
) -> PlusSamples:
    """The states of ``rows``, a ``mirror_fraction`` of them (a seeded pick) mirrored."""
    batch = samples.take(rows)
    if config.mirror_fraction <= 0:
        return batch  # no draw: runs without mirrors keep their random stream
    flip = rng.random(len(rows)) < config.mirror_fraction
    if not flip.any():
        return batch
    seen = mirrored(batch.take(flip), beam_pool)
    for f in batch.__dataclass_fields__:  # take() gave the batch arrays of its own
        getattr(batch, f)[flip] = getattr(seen, f)
    return batch


def train_epoch(
    model: PlusNet,
    optimizer: torch.optim.Optimizer,
    samples: PlusSamples,
    config: PlusTrainConfig,
    rng: np.random.Generator,
) -> dict[str, float]:
    """One shuffled pass; the mean loss and its parts."""
    model.train()
    weights = _weights(samples, config)
    order = rng.permutation(len(samples))
    totals: dict[str, float] = {"loss": 0.0, "direction": 0.0, "speed": 0.0, "perception": 0.0}
    count = 0
    for lo in range(0, len(order), config.batch_size):
        rows = np.sort(order[lo : lo + config.batch_size])
        if len(rows) < 2:
            continue
        # Adam's weight decay leaves subnormal weights, which make the passes up to 3x slower:
        # flushed to zero there, where their products vanish in sums anyway. Not in the
        # optimiser step: Adam's normalised update of a subnormal weight is not negligible.
        with flush_denormals():
            batch = _batch(samples, rows, config, model.config.beam_pool, rng)
            loss, parts = _loss(model, _tensors(batch, weights[rows]), config)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
        optimizer.step()
        totals["loss"] += float(loss.detach()) * len(rows)
        for k, v in parts.items():
            totals[k] += v * len(rows)
        count += len(rows)
    return {k: v / max(count, 1) for k, v in totals.items()}


# ---------------------------------------------------------------------------- closed loop
def closed_loop(
    model: PlusNet, scene: Scene, people: list[int], sim: SimConfig, recorder: bool = False
) -> tuple[list, RolloutRecorder | None]:
    """Drive the policy on ``people`` of ``scene``: the episode records and, if asked, the
    recorder of the states it reached (with ``known_map``, the scans the network read: the
    map's returns taken out)."""
    network = NetworkPolicy(model.eval(), METHOD, fast=False)
    recording = RolloutRecorder(network) if recorder else None
    driver = with_known_map(recording or network, model.config.known_map)
    with torch.inference_mode():
        records = drive(driver, scene, people, sim).records
    return records, recording


@torch.no_grad()
def _perception_quality(model: PlusNet, samples: PlusSamples) -> dict[str, float]:
    """Open-loop diagnostic: person-beam recall and precision on recorded states."""
    model.eval()
    probs = []
    for lo in range(0, len(samples), 1024):
        rows = np.arange(lo, min(lo + 1024, len(samples)))
        _, _, logit, _ = model.heads(
            torch.from_numpy(samples.scans_m[rows]),
            torch.from_numpy(samples.velocities_mps[rows]),
            torch.from_numpy(samples.goal_distance_m[rows]),
        )
        probs.append(torch.sigmoid(logit).numpy())
    return perceived(np.concatenate(probs), samples.person, model.config.person_threshold)


def path_deviation_m(path_xy_m: np.ndarray, human_xy_m: np.ndarray) -> float:
    """Mean distance (m) of the robot's path points to the nearest point of the person's."""
    d = np.linalg.norm(path_xy_m[:, None, :] - human_xy_m[None, :, :], axis=-1)
    return float(d.min(axis=1).mean())


def validation_figures(records: list) -> dict[str, float]:
    """Goal rate, contacts per episode, mean path deviation and the selection score."""
    if not records:
        return {}
    goal = float(np.mean([r.end == "goal" for r in records]))
    contacts = float(np.mean([r.contacts for r in records]))
    deviation = float(np.mean([path_deviation_m(r.path_xy_m, r.human_xy_m) for r in records]))
    return {
        "episodes": len(records),
        "goal_rate": goal,
        "contacts": contacts,
        "path_deviation_m": deviation,
        "score": 10.0 * (1.0 - goal) + deviation + contacts,
    }


# ---------------------------------------------------------------------------- the run
RoundCallback = Callable[[int, dict[str, Any]], "bool | None"]


def plus_train_config(**values: Any) -> PlusTrainConfig:
    """A :class:`PlusTrainConfig` of ``values`` over its defaults; a value for a field the
    trainer does not have is one error naming it (its fields are the trainer's to change)."""
    names = {f.name for f in dataclasses.fields(PlusTrainConfig)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise DeepMotionError(
            f"the deepmotion_plus trainer has no setting {', '.join(unknown)} "
            f"(PlusTrainConfig has {', '.join(sorted(names))})"
        )
    return PlusTrainConfig(**values)


def train_plus(
    config: PlusTrainConfig,
    scenes: list[Scene],
    out_dir: str | Path,
    *,
    split: Split | None = None,
    model_config: PlusConfig | None = None,
    progress: bool = True,
    on_round_end: RoundCallback | None = None,
    resume: bool = False,
) -> Path:
    """Train ``deepmotion_plus`` on ``scenes`` into ``out_dir``; the path of ``best.pt``.

    ``on_round_end(round, row)`` is called after each round's files are written; returning
    False stops the run there. With ``resume``, the interrupted run in ``out_dir`` goes on from
    its ``last.pt`` (:mod:`deepmotion.training.plus_state`; the same settings required) and
    ends with the weights of an uninterrupted run. The folder, its lock and the resume checks:
    :func:`~deepmotion.training.run_folder.train_in_folder`.
    """
    from deepmotion.training.trainers import trainer_for

    return train_in_folder(
        trainer_for(METHOD),
        config,
        scenes,
        out_dir,
        split=split,
        model_config=model_config,
        progress=progress,
        resume=resume,
        on_unit_end=on_round_end,
    )


def read_plus_state(last: Path, config: PlusTrainConfig) -> SavedState:
    """The checked ``last.pt`` of an interrupted run (a damaged or foreign file: one error)."""
    state, saved_config, model = load_plus_state(last, len(config.round_epochs))
    return SavedState(state, saved_config, model)


def begin_plus(
    model_config: PlusConfig | None, saved: SavedState | None, last: Path
) -> tuple[PlusConfig, tuple[PlusTrainState, dict[str, Any]] | None]:
    """The model settings and (saved state, weights) of the run: a new one (``saved`` None;
    ``model_config`` default ``PlusConfig()``) or the interrupted one, its model checked."""
    if saved is None:
        return model_config or PlusConfig(), None
    net, meta = model_from_payload(saved.model, last)
    if meta.method != METHOD or not isinstance(meta.model_config, PlusConfig):
        raise DeepMotionError(f"last.pt holds a {meta.method} model, not {METHOD}", file=last)
    return meta.model_config, (saved.state, net.state_dict())


@dataclass
class _Run:
    """One run's fixed parts (people, labels, simulators) and what it carries from epoch to
    epoch (model, optimiser, generator, state, states so far); :meth:`save` writes last.pt."""

    config: PlusTrainConfig
    out_dir: Path
    split: Split
    model_config: PlusConfig
    seeds: dict[str, np.random.SeedSequence]
    labels: LabelConfig
    by_name: dict[str, Scene]
    train_people: dict[str, list[int]]
    val_people: dict[str, list[int]]
    sim: SimConfig
    rng: np.random.Generator
    samples: PlusSamples
    val_states: PlusSamples | None
    model: PlusNet
    optimizer: torch.optim.Optimizer
    state: PlusTrainState
    t_start: float
    elapsed_before_s: float = 0.0  # the interrupted run's training time

    def save(self, round_start: float, round_before_s: float) -> None:
        now = time.perf_counter()
        state = self.state
        state.numpy_rng = self.rng.bit_generator.state
        state.optimizer = self.optimizer.state_dict()
        state.round_time_s = round_before_s + now - round_start
        state.train_time_s = self.elapsed_before_s + now - self.t_start
        model_payload = checkpoint_payload(self.model, self.model_config, self.config, self.split)
        save_plus_state(self.out_dir / LAST_FILE, state, self.config.to_json(), model_payload)


def _run(
    config: PlusTrainConfig,
    scenes: list[Scene],
    out_dir: Path,
    split: Split,
    model_config: PlusConfig,
    progress: bool,
    on_round_end: RoundCallback | None,
    resumed: tuple[PlusTrainState, dict[str, Any]] | None = None,
) -> Path:
    """The rounds: each aggregates the policy's own states (but round 0), trains its epochs
    (last.pt after every one), validates in closed loop and keeps the best round."""
    run = _start(config, scenes, out_dir, split, model_config)
    if resumed is not None:
        _restore(run, *resumed)
        if progress:
            print(f"resumed at round {run.state.round}, epoch {run.state.epochs_done}")
    state = run.state
    for rnd in range(state.round, len(config.round_epochs)):
        start = time.perf_counter()
        round_before_s = state.round_time_s  # this round's time before a resume (else 0)
        if rnd > 0 and not state.aggregated:
            _aggregate(run, rnd)
            run.save(start, round_before_s)
        for _ in range(state.epochs_done, config.round_epochs[rnd]):
            state.losses = train_epoch(run.model, run.optimizer, run.samples, config, run.rng)
            state.epochs_done += 1
            run.save(start, round_before_s)
        row, score = _validated_row(run, rnd, round_before_s + time.perf_counter() - start)
        state.history.append(row)
        if score < state.best_score:
            state.best_score, state.best_round = score, rnd
            extra = {"round": rnd, "metrics": row, SCENE_FOLDERS: scene_folders(scenes)}
            save_checkpoint(out_dir / "best.pt", run.model, model_config, config, split, extra)
        # The round is closed: the next one starts with its aggregation.
        state.round, state.epochs_done, state.aggregated = rnd + 1, 0, False
        state.losses = {}
        state.finished = state.round == len(config.round_epochs)
        run.save(time.perf_counter(), 0.0)
        _write_metrics(
            out_dir, config, model_config, state.history, state.best_round, state.train_time_s
        )
        if progress:
            print(_round_line(row, state.best_round == rnd))
        if on_round_end is not None and on_round_end(rnd, row) is False:
            break
    if state.finished:
        for r in range(1, len(config.round_epochs)):
            rollout_file(out_dir, r).unlink(missing_ok=True)
    from deepmotion.training.curve import plot_plus_curve

    plot_plus_curve(state.history, out_dir / "training_curve.png", title=METHOD)
    return out_dir / "best.pt"


def _start(
    config: PlusTrainConfig,
    scenes: list[Scene],
    out_dir: Path,
    split: Split,
    model_config: PlusConfig,
) -> _Run:
    """A new run's parts: its people, the recorded and perturbed states of the training people
    (built again, the same, when resumed: they are drawn from the seed), a seeded model."""
    seeds = streams(config.seed)
    labels = config.label_config(model_config)
    by_name = {s.name: s for s in scenes}
    train_people, val_people = _people(scenes, split, config)
    sim = SimConfig(lidar_range_m=config.lidar_range_m, max_steps=config.validation_max_steps)
    rng = np.random.default_rng(seeds["epochs"])
    t_start = time.perf_counter()
    parts = []
    sampler = np.random.default_rng(seeds["sampling"])
    for name, ids in train_people.items():
        if ids:
            steps = _drawn_steps(by_name[name], ids, labels, config, sampler)
            parts.append(recorded_samples(by_name[name], ids, labels, steps))
            if config.perturbed_copies:
                parts.append(
                    perturbed_samples(
                        by_name[name], ids, config.perturbed_copies, rng, labels, steps
                    )
                )
    samples = concatenate(parts)
    val_parts = [recorded_samples(by_name[n], ids, labels) for n, ids in val_people.items() if ids]
    val_states = concatenate(val_parts) if val_parts else None
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(torch_seed(seeds["init"]))
        model = PlusNet(model_config)
    model.set_speed_bias(float(np.mean(samples.speed_mps[samples.kind == 0])))
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    # seeds["dropout"] stays reserved: this network has no dropout.
    return _Run(
        config=config,
        out_dir=out_dir,
        split=split,
        model_config=model_config,
        seeds=seeds,
        labels=labels,
        by_name=by_name,
        train_people=train_people,
        val_people=val_people,
        sim=sim,
        rng=rng,
        samples=samples,
        val_states=val_states,
        model=model,
        optimizer=optimizer,
        state=PlusTrainState(numpy_rng=rng.bit_generator.state),
        t_start=t_start,
    )


def _restore(run: _Run, state: PlusTrainState, weights: dict[str, Any]) -> None:
    """Where the interrupted run was: its weights, optimiser, generator and rollout states."""
    run.state = state
    run.model.load_state_dict(weights)
    run.optimizer.load_state_dict(state.optimizer)
    run.rng.bit_generator.state = state.numpy_rng
    done = state.round if state.aggregated else state.round - 1
    run.samples = concatenate(
        [run.samples, *(load_rollouts(rollout_file(run.out_dir, r)) for r in range(1, done + 1))]
    )
    run.elapsed_before_s = state.train_time_s


def _aggregate(run: _Run, rnd: int) -> None:
    """Drive the policy on (a draw of) the training people, add the states it reached (kept in
    rollouts_ROUND.npz) to the run's states."""
    rollout_sim = dataclasses.replace(run.sim, max_steps=run.config.rollout_max_steps)
    added = []
    drawn = _rollout_people(run.train_people, run.config, run.seeds["sampling"], rnd)
    for name, ids in drawn.items():
        if not ids:
            continue
        scene = run.by_name[name]
        _, recorder = closed_loop(run.model, scene, ids, rollout_sim, recorder=True)
        added.append(
            rollout_samples(
                scene,
                ids,
                recorder,
                run.labels,
                max_steps_per_episode=run.config.rollout_steps_per_episode,
                rng=run.rng,
            )
        )
    if any(len(a) for a in added):
        new = concatenate(added)
    else:
        new = run.samples.take(np.zeros(0, np.int64))
    save_rollouts(rollout_file(run.out_dir, rnd), new)
    run.samples = concatenate([run.samples, new])
    run.state.aggregated = True


def _validated_row(run: _Run, rnd: int, time_s: float) -> tuple[dict[str, Any], float]:
    """The round's row after a closed-loop run on the validation people, and its selection
    score (lower is better)."""
    records = []
    for name, ids in run.val_people.items():
        if ids:
            records += closed_loop(run.model, run.by_name[name], ids, run.sim)[0]
    val = validation_figures(records)
    if run.val_states is not None and len(run.val_states):
        quality = _perception_quality(run.model, run.val_states)
        val.update({f"perception_{k}": v for k, v in quality.items()})
    return {
        "round": rnd,
        "epochs": run.config.round_epochs[rnd],
        "samples": len(run.samples),
        "samples_by_kind": np.bincount(run.samples.kind, minlength=3).tolist(),
        **{f"train_{k}": v for k, v in run.state.losses.items()},
        **{f"val_{k}": v for k, v in val.items()},
        "time_s": time_s,
    }, val.get("score", -rnd)


def _round_line(row: dict[str, Any], best: bool) -> str:
    val = ""
    if "val_score" in row:
        val = (
            f"  val: goal {100 * row['val_goal_rate']:.1f} %, contacts {row['val_contacts']:.3f}, "
            f"path deviation {row['val_path_deviation_m']:.3f} m"
        )
    return (
        f"round {row['round']}: {row['samples']} states, loss {row.get('train_loss', float('nan')):.3f}"
        f"{val}  {row['time_s']:.0f} s" + ("  *" if best else "")
    )


def _write_metrics(
    out_dir: Path,
    config: PlusTrainConfig,
    model_config: PlusConfig,
    history: list[dict[str, Any]],
    best_round: int,
    train_time_s: float,
) -> None:
    write_json(
        out_dir / "metrics.json",
        {
            "method": METHOD,
            "config": config.to_json(),
            "model_config": dataclasses.asdict(model_config),
            "rounds": history,
            "best_round": best_round,
            "best": history[best_round] if best_round >= 0 else None,
            "train_time_s": train_time_s,
        },
    )
