"""Checkpoints that rebuild their own model: weights + model config + run config + split.

A checkpoint is a ``torch.save``'d dict of plain values only (dicts, lists, numbers, strings and
tensors), so it loads with ``torch.load(..., weights_only=True)``::

    {"format": "deepmotion-checkpoint", "version": 1, "method": KEY,
     "model_config": {...}, "run_config": {...}, "split": {...} | None,
     "extra": {...}, "state_dict": {...}}
"""

from __future__ import annotations

import dataclasses
import errno
import io
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from deepmotion.data.parsing import NOT_REGULAR
from deepmotion.data.split import Split
from deepmotion.errors import DeepMotionError
from deepmotion.io import write_atomic
from deepmotion.models.base import StateNetwork
from deepmotion.models.deepmotion_net import DeepMotionConfig
from deepmotion.models.detour import with_detour
from deepmotion.models.emp import EMPConfig
from deepmotion.models.grp import GRPConfig
from deepmotion.models.known_map import with_known_map
from deepmotion.models.names import PLUS
from deepmotion.models.plus import PlusConfig
from deepmotion.models.policy import runtime_policy
from deepmotion.models.registry import (
    ModelConfig,
    build_model,
    check_state_shapes,
    config_from_dict,
    config_to_dict,
    expected_shapes,
)
from deepmotion.simulator.policy import Policy

FORMAT = "deepmotion-checkpoint"
VERSION = 1
# The key of ``extra`` holding the scenes of the run, {name: folder} (data.scene.scene_folders):
# where ``evaluate --checkpoint`` without ``--data`` finds the checkpoint's test people.
SCENE_FOLDERS = "scene_folders"


@dataclass(frozen=True)
class Checkpoint:
    """What a checkpoint says about itself, besides the weights."""

    path: Path
    method: str
    model_config: ModelConfig
    run_config: dict[str, Any]
    split: Split | None
    extra: dict[str, Any]


def method_of(model_config: ModelConfig) -> str:
    """The method key a config builds."""
    if isinstance(model_config, DeepMotionConfig):
        return "deepmotion_lstm" if model_config.recurrent else "deepmotion_conv"
    if isinstance(model_config, GRPConfig):
        return "grp"
    if isinstance(model_config, EMPConfig):
        return "emp"
    if isinstance(model_config, PlusConfig):
        return PLUS
    raise DeepMotionError(f"not a model config: {type(model_config).__name__}")


def _plain(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        obj = dataclasses.asdict(obj)
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, bool | int | float | str):
        return obj
    if hasattr(obj, "item"):  # numpy scalars
        return obj.item()
    raise TypeError(f"cannot store {type(obj).__name__} in a checkpoint")


def checkpoint_payload(
    model: StateNetwork,
    model_config: ModelConfig,
    run_config: Any = None,
    split: Split | None = None,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The dict :func:`save_checkpoint` writes (also embedded in the trainer's ``last.pt``)."""
    return {
        "format": FORMAT,
        "version": VERSION,
        "method": method_of(model_config),
        "model_config": config_to_dict(model_config),
        "run_config": _plain(run_config or {}),
        "split": None if split is None else split.to_json(),
        "extra": _plain(extra or {}),
        "state_dict": {k: v.detach().clone() for k, v in model.state_dict().items()},
    }


def save_checkpoint(
    path: str | Path,
    model: StateNetwork,
    model_config: ModelConfig,
    run_config: Any = None,
    split: Split | None = None,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write a checkpoint atomically (temporary file, then rename)."""
    payload = checkpoint_payload(model, model_config, run_config, split, extra)
    return save_torch(path, payload)


def save_torch(path: str | Path, payload: Any) -> Path:
    """``torch.save`` ``payload`` to ``path`` atomically (temporary file, then rename): the
    file is serialised in memory first, so a failed write (a full disk) is the file system's
    own error, reported as one DeepMotionError naming ``path`` and the cause, and whatever
    ``path`` held before stays intact."""
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    try:
        return write_atomic(path, buffer.getvalue())
    except OSError as err:
        reason = err.strerror or type(err).__name__
        hint = "; free some space and resume" if err.errno == errno.ENOSPC else ""
        raise DeepMotionError(
            f"cannot be written ({reason}); the earlier file, if any, is unchanged{hint}",
            file=path,
        ) from None


# How the files torch.save writes begin: a zip archive (PyTorch >= 1.6), or the legacy format's
# pickle (protocol 2 and up); anything else is no checkpoint, and torch.load is not asked.
ZIP_MAGIC = b"PK\x03\x04"
PICKLE_MAGIC = b"\x80"


def read_payload(path: str | Path) -> dict[str, Any]:
    """The raw dict of a checkpoint-like file, or a DeepMotionError naming the file.

    Only plain values load (``torch.load(..., weights_only=True)``); a file holding other
    Python objects is refused, never loaded unsafely.
    """
    path = Path(path)
    if path.is_dir():
        raise DeepMotionError("is a folder; expected a checkpoint file (.pt)", file=path)
    if path.exists() and not path.is_file():
        raise DeepMotionError(f"{NOT_REGULAR}; expected a checkpoint file (.pt)", file=path)
    if not path.is_file():
        raise DeepMotionError("no such checkpoint file", file=path)
    try:
        with path.open("rb") as stream:
            head = stream.read(len(ZIP_MAGIC))
    except OSError as err:
        raise DeepMotionError(
            f"cannot be read ({err.strerror or type(err).__name__})", file=path
        ) from None
    if head != ZIP_MAGIC and not head.startswith(PICKLE_MAGIC):
        raise DeepMotionError(
            "not a deepmotion checkpoint (expected a file saved by deepmotion train)", file=path
        )
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except OSError as err:
        raise DeepMotionError(
            f"cannot be read ({err.strerror or type(err).__name__})", file=path
        ) from None
    except Exception as err:  # a damaged file raises anything from the unpickler
        raise DeepMotionError(_load_failure(err), file=path) from None
    if not isinstance(payload, dict):
        raise DeepMotionError("not a deepmotion checkpoint (expected a dict)", file=path)
    return payload


def _load_failure(err: Exception) -> str:
    """Our reason for a file ``torch.load(weights_only=True)`` refused, in place of PyTorch's
    (whose advice to load the file with ``weights_only=False`` would run any code it holds)."""
    text = str(err)
    foreign = re.search(r"GLOBAL ([\w.]+)", text)
    if foreign:
        return (
            f"not a deepmotion checkpoint: it holds a Python object ({foreign.group(1)}), and "
            "deepmotion loads only files of plain values (tensors, numbers, strings, lists, "
            "dicts) such as 'deepmotion train' writes"
        )
    first = text.splitlines()[0].strip() if text.strip() else type(err).__name__
    detail = "" if "weights" in first.lower() else f": {first}"
    return f"not a readable checkpoint (damaged, truncated or not a deepmotion file{detail})"


def _first_non_finite(state_dict: dict[str, torch.Tensor]) -> str | None:
    """The name of the first floating-point tensor holding NaN or inf, if any."""
    for name, tensor in state_dict.items():
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            return name
    return None


def with_decision(method: str, config: Any, decision: dict[str, Any] | None, path: str | Path):
    """``config`` with the decision settings ``decision`` (``deepmotion_plus`` only: the
    names of :data:`deepmotion.models.plus.DECISION_SETTINGS`, which no weight depends on)."""
    if not decision:
        return config
    from deepmotion.models.plus import DECISION_SETTINGS, PlusConfig

    if not isinstance(config, PlusConfig):
        raise DeepMotionError(f"{method} has no decision settings to change", file=path)
    unknown = sorted(set(decision) - set(DECISION_SETTINGS))
    if unknown:
        raise DeepMotionError(
            f"{', '.join(unknown)} is not a decision setting of {method} (those are "
            f"{', '.join(DECISION_SETTINGS)}; the others need a new training)",
            file=path,
        )
    return dataclasses.replace(config, **decision)


def model_from_payload(
    payload: dict[str, Any], path: str | Path, decision: dict[str, Any] | None = None
) -> tuple[StateNetwork, Checkpoint]:
    """Rebuild the model (eval mode) and the metadata from a checkpoint dict; weights must be
    finite. The config's sizes (``registry.check_config_sizes``, at most
    ``registry.MAX_PARAMETERS`` parameters) and the stored tensors' names and shapes are
    checked before the model is built. ``decision`` changes decision settings
    (:func:`with_decision`)."""
    if not isinstance(payload, dict):
        raise DeepMotionError("not a deepmotion checkpoint (expected a dict)", file=path)
    if payload.get("format") != FORMAT:
        raise DeepMotionError(
            f"not a deepmotion checkpoint (format {payload.get('format')!r})", file=path
        )
    if payload.get("version") != VERSION:
        raise DeepMotionError(
            f"checkpoint version {payload.get('version')!r}; this deepmotion reads version {VERSION}",
            file=path,
        )
    try:
        method = payload["method"]
        config = config_from_dict(method, dict(payload["model_config"]))
        config = with_decision(method, config, decision, path)
        # Sizes and stored shapes are checked before the model is built: a small file must
        # not make us allocate a huge network.
        state_dict = check_state_shapes(payload["state_dict"], expected_shapes(method, config))
        model = build_model(method, config)
        model.load_state_dict(state_dict)
        split = (
            None
            if payload.get("split") is None
            else Split.from_json(payload["split"], source=str(path))
        )
        run_config = dict(payload.get("run_config") or {})
        extra = dict(payload.get("extra") or {})
    except DeepMotionError as err:
        raise DeepMotionError(f"incompatible checkpoint: {err.reason}", file=path) from None
    except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as err:
        reason = (str(err).splitlines() or [type(err).__name__])[0]
        raise DeepMotionError(f"incompatible checkpoint ({reason})", file=path) from None
    bad = _first_non_finite(model.state_dict())
    if bad is not None:
        raise DeepMotionError(
            f"the weights are not finite: {bad} holds NaN or inf (a diverged training or a "
            "damaged file); expected finite numbers",
            file=path,
        )
    model.eval()
    meta = Checkpoint(
        path=Path(path),
        method=method,
        model_config=config,
        run_config=run_config,
        split=split,
        extra=extra,
    )
    return model, meta


def load_checkpoint(
    path: str | Path, *, decision: dict[str, Any] | None = None
) -> tuple[StateNetwork, Checkpoint]:
    """The model (in eval mode, on the CPU) and the metadata of a checkpoint; ``decision``
    changes ``deepmotion_plus``'s decision settings (:func:`with_decision`)."""
    return model_from_payload(read_payload(path), path, decision)


def load_policy(
    path: str | Path,
    *,
    name: str | None = None,
    device: str = "cpu",
    detour: bool = True,
    decision: dict[str, Any] | None = None,
    fast: bool = True,
    runtime: str = "torch",
) -> Policy:
    """A :class:`NetworkPolicy` driving the checkpoint's model, named by its method by default;
    for ``deepmotion_plus`` (unless ``detour`` is False) inside the detour that goes round the
    walls its scan shows (:mod:`deepmotion.models.detour`), with ``decision`` settings changed
    if given (:func:`with_decision`); with its ``known_map`` decision on, the network reads its
    scans with the static map's returns taken out (:mod:`deepmotion.models.known_map`).
    ``fast``: as for :class:`NetworkPolicy`. ``runtime``: ``"torch"`` (the default) or
    ``"onnx"``, the network run by ONNX Runtime on one thread
    (:class:`~deepmotion.models.onnx_runtime.OnnxNetworkPolicy`: within 1e-6 of PyTorch, not
    the same bits; ``fast`` and ``device`` are then not used)."""
    model, meta = load_checkpoint(path, decision=decision)
    network = runtime_policy(
        model, name or meta.method, meta.method, runtime, device=device, fast=fast
    )
    known_map = bool(getattr(model.config, "known_map", False))
    return with_detour(with_known_map(network, known_map), meta.method, detour)
