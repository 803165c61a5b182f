"""The training loop shared by every network (SPEC section 3).

Loss: MSE(speed) + cross-entropy(circular Gaussian, sigma ``sigma_bins``, around the label);
Adadelta (lr 1.0, L2 weight 0.001 as ``weight_decay``); rotation augmentation: every epoch each
training track is rotated by its own random integer number of degrees (exact, see
:meth:`Samples.rotated`). Recurrent networks learn from whole tracks (padded and masked, from a
zero state), the others from shuffled single steps. Early stopping watches the loss on a
validation slice of the TRAINING people (never the test people); the test figures are computed
every epoch for the record only.

Outputs in ``out_dir``: ``best.pt`` (the checkpoint of the epoch with the lowest validation
loss), ``last.pt`` (everything needed to resume: weights, optimiser, both random generators,
history), ``split.json``, ``metrics.json``, ``training_curve.png``. All written atomically.

Randomness: one seed. ``numpy.random.SeedSequence(seed)`` spawns the streams for the weight
initialisation, the validation slice, the epoch order and rotations (a numpy ``Generator``) and
the dropout masks (a ``torch.Generator``). An interrupted run resumed with ``resume=True`` ends
with the same weights as an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.io import write_json, write_with
from deepmotion.models.base import StateNetwork, count_parameters
from deepmotion.models.checkpoint import (
    checkpoint_payload,
    model_from_payload,
    read_payload,
    save_checkpoint,
)
from deepmotion.models.registry import METHODS, ModelConfig, build_model, default_config
from deepmotion.simulator.encoding import N_BINS
from deepmotion.simulator.lidar import LidarConfig
from deepmotion.simulator.samples import Samples, build_samples, concatenate
from deepmotion.training.batches import shuffled_batches
from deepmotion.training.curve import plot_training_curve
from deepmotion.training.loss import imitation_loss
from deepmotion.training.metrics import evaluate_samples
from deepmotion.training.split import Split, split_people

STATE_FORMAT = "deepmotion-train-state"
STATE_VERSION = 1
# Fields that may differ between an interrupted run and its resumption.
RESUMABLE_CHANGES = ("threads", "epochs")


@dataclass(frozen=True)
class TrainConfig:
    """How to train one method. Learning rate and weight decay as in the paper (Adadelta)."""

    method: str = "deepmotion_lstm"
    epochs: int = 12
    seed: int = 0
    sigma_bins: float = 5.0
    batch_steps: int = 64  # non-recurrent networks: states per batch
    batch_tracks: int = 4  # recurrent networks: whole tracks per batch
    lr: float = 1.0
    rho: float = 0.95  # Adadelta decay: Keras's default (the paper's lr 1.0 is Keras's default too)
    weight_decay: float = 0.001
    patience: int = 4  # epochs without a better validation loss before stopping
    validation_fraction: float = 0.1  # of the TRAINING people, for early stopping
    max_people: int | None = None  # cap on training people (test: half as many), quick runs
    rotate: bool = True
    lidar_range_m: float = 30.0
    threads: int = 1

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise DeepMotionError(
                f"unknown method {self.method!r}; expected one of {', '.join(METHODS)}"
            )
        if self.epochs < 1 or self.patience < 1 or self.batch_steps < 1 or self.batch_tracks < 1:
            raise DeepMotionError(f"epochs, patience and batch sizes must be >= 1: {self}")
        if self.sigma_bins <= 0:
            raise DeepMotionError(f"sigma_bins must be > 0, got {self.sigma_bins}")
        if not 0.0 <= self.validation_fraction < 1.0:
            raise DeepMotionError(
                f"validation_fraction must be in [0, 1), got {self.validation_fraction}"
            )
        if self.max_people is not None and self.max_people < 2:
            raise DeepMotionError(f"max_people must be >= 2, got {self.max_people}")
        if self.threads < 1:
            raise DeepMotionError(f"threads must be >= 1, got {self.threads}")

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, obj: dict[str, Any]) -> TrainConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in obj.items() if k in names})


@dataclass(frozen=True)
class RunSamples:
    train: Samples
    validation: Samples | None
    test: Samples


def _streams(seed: int) -> dict[str, np.random.SeedSequence]:
    names = ("init", "validation", "epochs", "dropout", "max_people")
    return dict(zip(names, np.random.SeedSequence(seed).spawn(len(names)), strict=True))


def _torch_seed(seq: np.random.SeedSequence) -> int:
    return int(seq.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def prepare_samples(scenes: list[Scene], split: Split, config: TrainConfig) -> RunSamples:
    """Build the samples of each scene once (in memory) and cut train / validation / test."""
    streams = _streams(config.seed)
    train_keys, test_keys = list(split.train), list(split.test)
    if config.max_people is not None:
        rng = np.random.default_rng(streams["max_people"])
        if len(train_keys) > config.max_people:
            train_keys = [
                train_keys[i]
                for i in sorted(rng.choice(len(train_keys), config.max_people, replace=False))
            ]
        n_test = max(1, config.max_people // 2)
        if len(test_keys) > n_test:
            test_keys = [
                test_keys[i] for i in sorted(rng.choice(len(test_keys), n_test, replace=False))
            ]
    n_val = int(round(config.validation_fraction * len(train_keys)))
    if config.validation_fraction > 0:
        n_val = min(max(n_val, 1), len(train_keys) - 1)
    val_rows = np.random.default_rng(streams["validation"]).permutation(len(train_keys))[:n_val]
    val_keys = {train_keys[i] for i in val_rows}
    fit_keys = [k for k in train_keys if k not in val_keys]
    by_name = {s.name: s for s in scenes}
    missing = sorted({name for name, _ in train_keys + test_keys} - set(by_name))
    if missing:
        raise DeepMotionError(f"the split names scene(s) {', '.join(missing)} that were not loaded")
    lidar = LidarConfig(range_m=config.lidar_range_m)
    parts: dict[str, list[Samples]] = {"train": [], "validation": [], "test": []}
    for name, scene in by_name.items():
        wanted = {
            "train": [p for s, p in fit_keys if s == name],
            "validation": [p for s, p in sorted(val_keys) if s == name],
            "test": [p for s, p in test_keys if s == name],
        }
        people = sorted({p for ids in wanted.values() for p in ids})
        if not people:
            continue
        built = build_samples(scene, people, lidar)
        track_of = {int(p): k for k, p in enumerate(built.person_id)}
        for side, ids in wanted.items():
            tracks = [track_of[p] for p in ids if p in track_of]
            if tracks:
                parts[side].append(built.select_tracks(np.array(tracks)))
    if not parts["train"] or not parts["test"]:
        raise DeepMotionError("no training or no test samples: the split leaves a side empty")
    return RunSamples(
        train=concatenate(parts["train"]),
        validation=concatenate(parts["validation"]) if parts["validation"] else None,
        test=concatenate(parts["test"]),
    )


def _rotate(samples: Samples, rng: np.random.Generator) -> Samples:
    """Each track rotated by its own random integer number of degrees."""
    shifts = rng.integers(0, N_BINS, size=samples.n_tracks)
    return samples.rotated(np.repeat(shifts, samples.track_lengths()))


def train_epoch(
    model: StateNetwork,
    optimizer: torch.optim.Optimizer,
    samples: Samples,
    config: TrainConfig,
    rng: np.random.Generator,
    progress: Any = None,
) -> float:
    """One pass over ``samples`` (rotated first if ``config.rotate``); the mean training loss."""
    model.train()
    if config.rotate:
        samples = _rotate(samples, rng)
    size = config.batch_tracks if model.recurrent else config.batch_steps
    total, count = 0.0, 0
    for batch in shuffled_batches(samples, size, recurrent=model.recurrent, rng=rng):
        n = int(batch.lengths.sum()) if batch.lengths is not None else len(batch.speed_mps)
        if n < 2:  # batch norm needs two steps; a lone one-step track is skipped this epoch
            continue
        logits, speed, _ = model(batch.state, lengths=batch.lengths)
        loss = imitation_loss(
            logits, speed, batch.direction_bin, batch.speed_mps, config.sigma_bins, batch.mask
        )
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        total += float(loss.detach()) * n
        count += n
        if progress is not None:
            progress.update(n)
            progress.set_postfix(loss=f"{total / count:.3f}")
    return total / max(count, 1)


@torch.no_grad()
def recompute_batch_norm(model: StateNetwork, samples: Samples, chunk_steps: int = 1024) -> None:
    """Set every batch norm's running statistics to those of ``samples`` ("precise BN").

    Training updates the running statistics by an exponential average of per-batch statistics;
    a batch of a few whole tracks is far from the population (a track keeps one direction and
    one neighbourhood), and evaluating with those averages cost the LSTM network most of its
    accuracy (29.7 % -> 2.8 % between two epochs on ETH; 10 % vs 42 % with the statistics
    recomputed over the training steps). Runs the per-step encoder over ``samples`` in chunks of
    ``chunk_steps`` steps, in the stored order (deterministic), accumulating a plain average.
    """
    norms = [m for m in model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    if not norms or len(samples) < 2:
        return
    was_training = model.training
    model.eval()
    momenta = [m.momentum for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # cumulative average
        m.train()
    for start in range(0, len(samples), chunk_steps):
        rows = np.arange(start, min(start + chunk_steps, len(samples)))
        if len(rows) >= 2:
            model.encode(torch.from_numpy(samples.states(rows)))
    for m, momentum in zip(norms, momenta, strict=True):
        m.momentum = momentum
    model.train(was_training)


def _new_run(config: TrainConfig, model_config: ModelConfig) -> tuple[StateNetwork, dict[str, Any]]:
    streams = _streams(config.seed)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(_torch_seed(streams["init"]))
        model = build_model(config.method, model_config)
    dropout = torch.Generator().manual_seed(_torch_seed(streams["dropout"]))
    state = {
        "epoch": 0,
        "history": [],
        "best_val": math.inf,
        "best_epoch": 0,
        "bad_epochs": 0,
        "finished": False,
        "stopped": "",
        "train_time_s": 0.0,
        "numpy_rng": np.random.default_rng(streams["epochs"]).bit_generator.state,
        "torch_rng": dropout.get_state(),
        "optimizer": None,
    }
    return model, state


def _check_resumable(saved: dict[str, Any], config: TrainConfig, path: Path) -> None:
    old = TrainConfig.from_json(saved)
    diff = [
        f.name
        for f in dataclasses.fields(TrainConfig)
        if f.name not in RESUMABLE_CHANGES and getattr(old, f.name) != getattr(config, f.name)
    ]
    if diff:
        changes = ", ".join(f"{n}: {getattr(old, n)!r} -> {getattr(config, n)!r}" for n in diff)
        raise DeepMotionError(
            f"cannot resume with a different configuration ({changes}); use the original "
            "settings or a new --out folder",
            file=path,
        )


def _epoch_line(config: TrainConfig, row: dict[str, Any], best: bool) -> str:
    val = "" if row["val_loss"] is None else f"  val {row['val_loss']:.4f}"
    return (
        f"epoch {row['epoch']:>3}/{config.epochs}  train {row['train_loss']:.4f}{val}"
        f"  test {row['test_loss']:.4f}  acc(+/-10 deg) {100 * row['test_direction_acc_10deg']:5.1f} %"
        f"  speed MAE {row['test_speed_mae_mps']:.3f} m/s  {row['time_s']:.1f} s"
        + ("  *" if best else "")
    )


def train_run(
    config: TrainConfig,
    scenes: list[Scene],
    out_dir: str | Path,
    *,
    split: Split | None = None,
    model_config: ModelConfig | None = None,
    progress: bool = True,
    resume: bool = False,
    on_epoch_end: Callable[[int, dict[str, Any]], None] | None = None,
) -> Path:
    """Train ``config.method`` on ``scenes``; the path of ``out_dir/best.pt``.

    ``split`` defaults to ``split_people(scenes, seed=config.seed)``. ``model_config`` defaults to
    the method's default. With ``resume``, an interrupted run in ``out_dir`` continues from
    ``last.pt`` (same configuration required); without it, an existing run there is an error
    (nothing is overwritten). ``on_epoch_end(epoch, row)`` is called after each epoch's files
    are written (tests use it to interrupt a run).
    """
    out_dir = Path(out_dir)
    last_path, _best_path, split_path = (
        out_dir / "last.pt",
        out_dir / "best.pt",
        out_dir / "split.json",
    )
    model_config = model_config or default_config(config.method)
    saved = None
    if last_path.exists():
        if not resume:
            raise DeepMotionError(
                "a training run is already here; pass --resume to continue it or choose another --out",
                file=out_dir,
            )
        saved = read_payload(last_path)
        if saved.get("format") != STATE_FORMAT or saved.get("version") != STATE_VERSION:
            raise DeepMotionError("not a deepmotion training state (last.pt)", file=last_path)
        _check_resumable(saved["config"], config, last_path)
        saved_split = Split.load(split_path) if split_path.exists() else None
        if saved_split is None:
            raise DeepMotionError(
                "the run has last.pt but no split.json; cannot resume", file=out_dir
            )
        if split is not None and split != saved_split:
            raise DeepMotionError(
                "the given split differs from the run's split.json", file=split_path
            )
        split = saved_split
    if split is None:
        split = split_people(scenes, seed=config.seed)

    threads = torch.get_num_threads()
    torch.set_num_threads(config.threads)
    try:
        return _train(config, scenes, out_dir, split, model_config, saved, progress, on_epoch_end)
    finally:
        torch.set_num_threads(threads)


def _train(
    config: TrainConfig,
    scenes: list[Scene],
    out_dir: Path,
    split: Split,
    model_config: ModelConfig,
    saved: dict[str, Any] | None,
    progress: bool,
    on_epoch_end: Callable[[int, dict[str, Any]], None] | None,
) -> Path:
    from tqdm.auto import tqdm

    last_path, best_path = out_dir / "last.pt", out_dir / "best.pt"
    if saved is None:
        model, state = _new_run(config, model_config)
        split.save(out_dir / "split.json")
    else:
        model, meta = model_from_payload(saved["model"], last_path)
        model_config = meta.model_config
        state = saved
        if (
            state["finished"]
            and state["bad_epochs"] < config.patience
            and state["epoch"] < config.epochs
        ):
            state["finished"] = False  # resumed with more epochs than the run had
    if state["finished"]:
        if progress:
            print(f"the run in {out_dir} has already finished ({state['stopped']})")
        return best_path

    data = prepare_samples(scenes, split, config)
    if state["epoch"] == 0:
        # Adadelta's first steps are ~1e-3: a speed output starting at 0 m/s takes many epochs
        # to reach walking speed, so it starts at the mean training speed instead.
        model.set_speed_bias(float(np.mean(data.train.speed_mps)))
    optimizer = torch.optim.Adadelta(
        model.parameters(), lr=config.lr, rho=config.rho, weight_decay=config.weight_decay
    )
    if state["optimizer"] is not None:
        optimizer.load_state_dict(state["optimizer"])
    rng = np.random.default_rng()
    rng.bit_generator.state = state["numpy_rng"]
    dropout = torch.Generator()
    dropout.set_state(state["torch_rng"])
    model.set_dropout_generator(dropout)
    sizes = {
        "train_steps": len(data.train),
        "validation_steps": len(data.validation or []),
        "test_steps": len(data.test),
        "train_tracks": data.train.n_tracks,
        "validation_tracks": 0 if data.validation is None else data.validation.n_tracks,
        "test_tracks": data.test.n_tracks,
    }
    if progress:
        print(
            f"{config.method}: {count_parameters(model):,} parameters; {sizes['train_steps']} "
            f"training steps ({sizes['train_tracks']} tracks), {sizes['validation_steps']} "
            f"validation, {sizes['test_steps']} test"
        )

    history: list[dict[str, Any]] = list(state["history"])
    eval_kw = {"sigma_bins": config.sigma_bins}
    while state["epoch"] < config.epochs and not state["finished"]:
        epoch = state["epoch"] + 1
        start = time.perf_counter()
        bar = tqdm(
            total=len(data.train),
            desc=f"epoch {epoch}/{config.epochs}",
            unit="step",
            leave=False,
            disable=not progress,
            mininterval=1.0,
        )
        train_loss = train_epoch(model, optimizer, data.train, config, rng, bar)
        bar.close()
        recompute_batch_norm(model, data.train)
        val = evaluate_samples(model, data.validation, **eval_kw) if data.validation else None
        test = evaluate_samples(model, data.test, **eval_kw)
        elapsed = time.perf_counter() - start
        row = {
            "epoch": epoch,
            "train_loss": train_loss,
            "val_loss": None if val is None else val["loss"],
            "val_direction_acc_10deg": None if val is None else val["direction_acc_10deg"],
            "test_loss": test["loss"],
            "test_direction_acc_10deg": test["direction_acc_10deg"],
            "test_direction_error_deg": test["direction_error_deg"],
            "test_speed_mae_mps": test["speed_mae_mps"],
            "time_s": elapsed,
        }
        history.append(row)
        watched = row["val_loss"] if val is not None else row["train_loss"]
        improved = watched < state["best_val"]
        if improved:
            state.update(best_val=watched, best_epoch=epoch, bad_epochs=0)
            save_checkpoint(
                best_path,
                model,
                model_config,
                config,
                split,
                {"epoch": epoch, "metrics": row, "samples": sizes},
            )
        else:
            state["bad_epochs"] += 1
        state.update(epoch=epoch, history=history, train_time_s=state["train_time_s"] + elapsed)
        if state["bad_epochs"] >= config.patience:
            state.update(
                finished=True,
                stopped=f"early stop: no better validation loss in {config.patience} epochs",
            )
        elif epoch >= config.epochs:
            state.update(finished=True, stopped=f"reached {config.epochs} epochs")
        state.update(
            numpy_rng=rng.bit_generator.state,
            torch_rng=dropout.get_state(),
            optimizer=optimizer.state_dict(),
        )
        _save_state(last_path, model, model_config, config, split, state)
        _write_reports(out_dir, config, model, model_config, state, sizes)
        if progress:
            tqdm.write(_epoch_line(config, row, improved))
        if on_epoch_end is not None:
            on_epoch_end(epoch, row)
    if progress:
        best = history[state["best_epoch"] - 1]
        print(
            f"{state['stopped']}; best epoch {state['best_epoch']}: test acc(+/-10 deg) "
            f"{100 * best['test_direction_acc_10deg']:.1f} %, speed MAE "
            f"{best['test_speed_mae_mps']:.3f} m/s; {state['train_time_s']:.0f} s of training; "
            f"checkpoint {best_path}"
        )
    return best_path


def _save_state(
    path: Path,
    model: StateNetwork,
    model_config: ModelConfig,
    config: TrainConfig,
    split: Split,
    state: dict[str, Any],
) -> None:
    payload = dict(state)
    payload.update(
        format=STATE_FORMAT,
        version=STATE_VERSION,
        config=config.to_json(),
        model=checkpoint_payload(model, model_config, config, split),
    )
    write_with(path, lambda fh: torch.save(payload, fh))


def _write_reports(
    out_dir: Path,
    config: TrainConfig,
    model: StateNetwork,
    model_config: ModelConfig,
    state: dict[str, Any],
    sizes: dict[str, int],
) -> None:
    history = state["history"]
    write_json(
        out_dir / "metrics.json",
        {
            "method": config.method,
            "config": config.to_json(),
            "model_config": dataclasses.asdict(model_config),
            "parameters": count_parameters(model),
            "samples": sizes,
            "epochs": history,
            "best_epoch": state["best_epoch"],
            "best": history[state["best_epoch"] - 1] if state["best_epoch"] else None,
            "finished": state["finished"],
            "stopped": state["stopped"],
            "train_time_s": state["train_time_s"],
        },
    )
    plot_training_curve(history, out_dir / "training_curve.png", title=config.method)
