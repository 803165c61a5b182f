"""The simulator's options, declared once (:data:`SIM_OPTIONS`, one per SimConfig field) and
added as one group to ``evaluate`` and ``render`` (``--route`` also to ``reproduce`` and
``sweep``); ``--no-detour`` and ``--runtime`` (a row's, not the simulator's); :func:`sim_config` builds the
SimConfig, whose own checks are the only ones, their error said on one line with the options.
Light on purpose: the parsers are built for every ``--help``, so this module loads no
network, no numpy and no pipeline; the commands load those when they run."""

from __future__ import annotations

import argparse
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.row_keys import BASELINES
from deepmotion.models.names import RUNTIMES
from deepmotion.simulator.config import CROWD_MODES, SimConfig

BASELINE_LIST = ", ".join(BASELINES)


@dataclass(frozen=True)
class SimOption:
    """The option (then its aliases) that sets SimConfig's ``field``; ``help`` may name the
    field's default (``{default}``) and a command's own note (``{note}``)."""

    flags: tuple[str, ...]
    field: str
    help: str
    argparse: Mapping[str, Any] = field(default_factory=dict)

    def add(self, group: argparse._ActionsContainer, note: str = "") -> None:
        default = getattr(SimConfig, self.field)
        group.add_argument(
            *self.flags,
            dest=self.field,
            default=default,
            help=self.help.format(default=default, note=note),
            **self.argparse,
        )


SIM_OPTIONS = (
    SimOption(
        ("--lidar-range", "--lidar-range-m"),
        "lidar_range_m",
        "LiDAR range in metres (default {default:g}{note})",
        {"type": float},
    ),
    SimOption(
        ("--max-steps",), "max_steps", "episode step limit (default {default}{note})", {"type": int}
    ),
    SimOption(
        ("--crowd",),
        "crowd",
        "the other people: replay (as recorded, default), reactive (simulated from their "
        "recorded starts and goals, making way for the robot by the social force model; {note}), "
        "power_law (the same people by the social force model with the time-to-collision power "
        "law, anticipating collisions) or orca (the same people moved by ORCA; pip install "
        "'deepmotion[orca]')",
        {"choices": CROWD_MODES},
    ),
    SimOption(
        ("--people-blind",),
        "lidar_sees_people",
        "a LiDAR that sees the static map only{note}; contacts and gaps still count the people",
        {"action": "store_false"},
    ),
    SimOption(
        ("--route",),
        "route",
        "the robot knows the static map: wherever a wall lies on the straight line to its "
        "goal, every method is shown the goal of the map's shortest path instead (scenes "
        "without a map are unchanged; trainings are never routed)",
        {"action": "store_true"},
    ),
)


def add_sim_options(
    p: argparse.ArgumentParser,
    notes: Mapping[str, str] | None = None,
    *,
    fields: Iterable[str] = tuple(o.field for o in SIM_OPTIONS),
) -> None:
    """The options of ``fields`` (SimConfig's), as one group; ``notes``: a command's own
    words on some of them, by field."""
    wanted = set(fields)
    group = p.add_argument_group("simulator")
    for option in SIM_OPTIONS:
        if option.field in wanted:
            option.add(group, (notes or {}).get(option.field, ""))


def add_route_option(p: argparse.ArgumentParser) -> None:
    """``--route`` alone (``reproduce``, ``sweep``): every row routed on the static map."""
    add_sim_options(p, fields=("route",))


def add_detour_option(p: argparse.ArgumentParser) -> None:
    """``--no-detour``: drive ``deepmotion_plus``'s network alone (``deepmotion.models.detour``)."""
    p.add_argument(
        "--no-detour",
        action="store_true",
        help="drive deepmotion_plus's network alone, without the detour that goes round the "
        "walls its scan shows (the row deepmotion_plus@nodetour); other methods never detour",
    )


def add_runtime_option(p: argparse.ArgumentParser) -> None:
    """``--runtime torch|onnx``: what runs the checkpoints' networks (``load_policy``'s
    ``runtime``; ``deepmotion.models.onnx_runtime``)."""
    p.add_argument(
        "--runtime",
        choices=RUNTIMES,
        default=RUNTIMES[0],
        help="what runs the checkpoints' networks: torch (PyTorch, the default: the tables' "
        "own outputs) or onnx (ONNX Runtime on one thread, needs the onnx extra: the same "
        "headings, speeds within 1e-6, not the same bits; docs/models.md)",
    )


def add_decision_option(p: argparse.ArgumentParser) -> None:
    """``--plus-setting NAME=VALUE``: a decision setting of ``deepmotion_plus`` changed at
    evaluation (no weight depends on it: the checkpoint is driven with it)."""
    p.add_argument(
        "--plus-setting",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="drive deepmotion_plus checkpoints with one of their decision settings changed "
        "(e.g. safety_weight=1, follow_pace=true, known_map=true; repeat for several; "
        "results.json records them as plus_decision)",
    )


def setting_value(text: str) -> object:
    """A ``--plus-setting`` value: none, true, false, an integer, a number, else the text."""
    lowered = text.strip().lower()
    if lowered in ("none", "null"):
        return None
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def decision_settings(items: list[str]) -> dict[str, object]:
    """The decision settings of ``--plus-setting NAME=VALUE`` items; a one-line error for a
    name that is not one (those need a new training: ``reproduce --plus-setting``)."""
    from deepmotion.models.plus import DECISION_SETTINGS

    settings: dict[str, object] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or name not in DECISION_SETTINGS:
            raise DeepMotionError(
                f"--plus-setting expects NAME=VALUE with NAME a decision setting of "
                f"deepmotion_plus ({', '.join(DECISION_SETTINGS)}), got {item!r}"
            )
        settings[name] = setting_value(value)
    return settings


def sim_config(args: argparse.Namespace) -> SimConfig:
    """The simulator settings of the options of :data:`SIM_OPTIONS` the command has (the
    others at their defaults); SimConfig's check failing is one error naming the options
    given other values than the defaults."""
    given = {o.field: getattr(args, o.field) for o in SIM_OPTIONS if hasattr(args, o.field)}
    try:
        return SimConfig(**given)
    except DeepMotionError as err:
        changed = [
            o.flags[0] if "action" in o.argparse else f"{o.flags[0]} {given[o.field]}"
            for o in SIM_OPTIONS
            if o.field in given and given[o.field] != getattr(SimConfig, o.field)
        ]
        raise DeepMotionError(f"{', '.join(changed)}: {err.reason}") from None
