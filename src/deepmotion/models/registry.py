"""The learned methods by key, each built from its typed, frozen config."""

from __future__ import annotations

import dataclasses
from typing import Any

from deepmotion.errors import DeepMotionError
from deepmotion.models.base import StateNetwork
from deepmotion.models.deepmotion_net import DeepMotionConfig, DeepMotionNet
from deepmotion.models.emp import EMPConfig, EMPNet
from deepmotion.models.grp import GRPConfig, GRPNet
from deepmotion.models.plus import PlusConfig, PlusNet

# The paper's four networks (the reproduction) and our own planner.
PAPER_METHODS = ("deepmotion_lstm", "deepmotion_conv", "grp", "emp")
METHODS = (*PAPER_METHODS, "deepmotion_plus")

ModelConfig = DeepMotionConfig | GRPConfig | EMPConfig | PlusConfig

_CONFIG_TYPES: dict[str, type] = {
    "deepmotion_lstm": DeepMotionConfig,
    "deepmotion_conv": DeepMotionConfig,
    "grp": GRPConfig,
    "emp": EMPConfig,
    "deepmotion_plus": PlusConfig,
}

# Fields added to a config after checkpoints had been written without them: what their absence
# meant (so an older checkpoint keeps behaving as it did when it was trained).
_ADDED_LATER: dict[type, dict[str, Any]] = {
    PlusConfig: {"view_range_m": None, "pace_features": False}
}


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise DeepMotionError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")


def default_config(method: str) -> ModelConfig:
    """The default (paper-sized) config of ``method``."""
    _check_method(method)
    if method == "deepmotion_conv":
        return DeepMotionConfig(recurrent=False, n_conv_layers=11)
    return _CONFIG_TYPES[method]()


def is_recurrent(method: str) -> bool:
    """Whether ``method``'s network carries a state across steps."""
    if method == "deepmotion_plus":
        return True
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
