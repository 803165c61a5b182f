"""The learned methods by key, each built from its typed, frozen config."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import torch

from deepmotion.errors import DeepMotionError
from deepmotion.models.base import StateNetwork
from deepmotion.models.deepmotion_net import DeepMotionConfig, DeepMotionNet
from deepmotion.models.emp import EMPConfig, EMPNet
from deepmotion.models.grp import GRPConfig, GRPNet
from deepmotion.models.names import METHODS, PAPER_METHODS, PLUS  # noqa: F401 (re-exported)
from deepmotion.models.plus import PlusConfig, PlusNet

ModelConfig = DeepMotionConfig | GRPConfig | EMPConfig | PlusConfig

_CONFIG_TYPES: dict[str, type] = {
    "deepmotion_lstm": DeepMotionConfig,
    "deepmotion_conv": DeepMotionConfig,
    "grp": GRPConfig,
    "emp": EMPConfig,
    PLUS: PlusConfig,
}

# Fields added to a config after checkpoints had been written without them: what their absence
# meant (so an older checkpoint keeps behaving as it did when it was trained).
_ADDED_LATER: dict[type, dict[str, Any]] = {
    PlusConfig: {"view_range_m": None, "pace_features": False, "follow_pace": False}
}


# Bounds on what a stored config may claim, checked before anything is built from it (a
# checkpoint is input): every integer size at most MAX_CONFIG_INT, every tuple of sizes at
# most MAX_CONFIG_ENTRIES long, and the network at most MAX_PARAMETERS stored numbers (the
# defaults: 0.2-3.1 million).
MAX_CONFIG_INT = 4096
MAX_CONFIG_ENTRIES = 64
MAX_PARAMETERS = 50_000_000


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise DeepMotionError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")


def default_config(method: str) -> ModelConfig:
    """The default (paper-sized) config of ``method``."""
    _check_method(method)
    if method == "deepmotion_conv":
        return DeepMotionConfig(recurrent=False, n_conv_layers=11)
    return _CONFIG_TYPES[method]()


def decision_settings(method: str) -> tuple[str, ...]:
    """The decision settings of ``method``'s network (its config says; none for most): what a
    trained checkpoint may be driven with changed (``load_policy(..., decision=...)``)."""
    _check_method(method)
    return tuple(getattr(_CONFIG_TYPES[method], "decision_settings", ()))


def is_recurrent(method: str) -> bool:
    """Whether ``method``'s network carries a state across steps (its config says)."""
    return bool(getattr(default_config(method), "recurrent", False))


def config_from_dict(method: str, values: dict[str, Any]) -> ModelConfig:
    """Rebuild ``method``'s config from plain values (as stored in a checkpoint)."""
    _check_method(method)
    cls = _CONFIG_TYPES[method]
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise DeepMotionError(f"{cls.__name__} has no field(s) {', '.join(unknown)}")
    return dataclasses.replace(default_config(method), **{**_ADDED_LATER.get(cls, {}), **values})


def config_to_dict(config: ModelConfig) -> dict[str, Any]:
    """Plain values (lists, numbers, strings) of a config, loadable with weights_only=True."""
    return {
        k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(config).items()
    }


def build_model(method: str, config: ModelConfig | dict | None = None) -> StateNetwork:
    """A freshly initialised network of ``method`` (torch's default generator initialises it)."""
    _check_method(method)
    if config is None:
        config = default_config(method)
    elif isinstance(config, dict):
        config = config_from_dict(method, config)
    if not isinstance(config, _CONFIG_TYPES[method]):
        raise DeepMotionError(
            f"method {method!r} needs a {_CONFIG_TYPES[method].__name__}, got {type(config).__name__}"
        )
    if method == "deepmotion_lstm" and not config.recurrent:
        raise DeepMotionError("deepmotion_lstm needs DeepMotionConfig(recurrent=True)")
    if method == "deepmotion_conv" and config.recurrent:
        raise DeepMotionError("deepmotion_conv needs DeepMotionConfig(recurrent=False)")
    if isinstance(config, DeepMotionConfig):
        return DeepMotionNet(config)
    if isinstance(config, GRPConfig):
        return GRPNet(config)
    if isinstance(config, PlusConfig):
        return PlusNet(config)
    return EMPNet(config)


def check_config_sizes(method: str, config: ModelConfig) -> None:
    """A DeepMotionError unless every integer field of ``config`` (and every entry of a tuple
    of integers) is an integer of at most :data:`MAX_CONFIG_INT` and every tuple has at most
    :data:`MAX_CONFIG_ENTRIES` entries: a config read from a file, checked before a network
    (or its geometry) is built from it."""
    defaults = default_config(method)
    for field in dataclasses.fields(config):
        value, default = getattr(config, field.name), getattr(defaults, field.name)
        if isinstance(default, tuple):
            if not isinstance(value, tuple) or len(value) > MAX_CONFIG_ENTRIES:
                raise DeepMotionError(
                    f"{field.name} has {len(value) if isinstance(value, tuple) else 'no'} "
                    f"entries; expected at most {MAX_CONFIG_ENTRIES}"
                )
            ints = [v for v in value if isinstance(v, int) and not isinstance(v, bool)]
            if default and isinstance(default[0], int) and ints and max(ints) > MAX_CONFIG_INT:
                raise DeepMotionError(
                    f"{field.name} claims a size of {max(ints)}; expected sizes of at most "
                    f"{MAX_CONFIG_INT}"
                )
        elif isinstance(default, int) and not isinstance(default, bool):
            if isinstance(value, bool) or not isinstance(value, int):
                raise DeepMotionError(f"{field.name} is {value!r}; expected an integer")
            if value > MAX_CONFIG_INT:
                raise DeepMotionError(
                    f"{field.name}={value} is more than the {MAX_CONFIG_INT} any deepmotion "
                    "network uses"
                )


def expected_shapes(method: str, config: ModelConfig) -> dict[str, tuple[int, ...]]:
    """The shape of every tensor of the state dict ``method``'s network of ``config`` has,
    found without allocating its weights (built on PyTorch's "meta" device, after
    :func:`check_config_sizes`); a DeepMotionError if it would hold more than
    :data:`MAX_PARAMETERS` numbers."""
    check_config_sizes(method, config)
    with torch.device("meta"):
        model = build_model(method, config)
    shapes = {name: tuple(t.shape) for name, t in model.state_dict().items()}
    total = sum(math.prod(shape) for shape in shapes.values())
    if total > MAX_PARAMETERS:
        raise DeepMotionError(
            f"the config claims a network of {total:,} parameters; expected at most "
            f"{MAX_PARAMETERS:,}"
        )
    return shapes


def check_state_shapes(
    state_dict: object, shapes: dict[str, tuple[int, ...]]
) -> dict[str, torch.Tensor]:
    """``state_dict`` if it holds exactly the tensors of ``shapes`` (names and shapes); else a
    DeepMotionError naming the first difference."""
    if not isinstance(state_dict, dict):
        raise DeepMotionError(f"the weights are a {type(state_dict).__name__}, not a dict")
    missing = [name for name in shapes if name not in state_dict]
    extra = [name for name in state_dict if name not in shapes]
    if missing or extra:
        what = f"no {missing[0]}" if missing else f"an unexpected {extra[0]}"
        raise DeepMotionError(
            f"the weights hold {what} ({len(missing)} missing, {len(extra)} unexpected); "
            "expected those of the network its config describes"
        )
    for name, shape in shapes.items():
        tensor = state_dict[name]
        if not isinstance(tensor, torch.Tensor):
            raise DeepMotionError(f"the weights' {name} is a {type(tensor).__name__}, not a tensor")
        if tuple(tensor.shape) != shape:
            raise DeepMotionError(
                f"the weights' {name} has shape {tuple(tensor.shape)}; the config's network "
                f"needs {shape}"
            )
    return state_dict
