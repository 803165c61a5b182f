"""Options that ``evaluate`` and ``render`` share: which rows (``--checkpoint``, ``--method``)
and the simulator's settings (``--lidar-range``, ``--max-steps``, ``--crowd``, ``--route``,
``--no-detour``). Light on purpose: the parsers are built for every ``--help``, so this module
loads no network, no numpy and no pipeline; the commands load those when they run."""

from __future__ import annotations

import argparse

from deepmotion.evaluation.row_keys import BASELINES
from deepmotion.simulator.config import CROWD_MODES, SimConfig

BASELINE_LIST = ", ".join(BASELINES)


def add_lidar_range_option(p: argparse.ArgumentParser, note: str = "") -> None:
    p.add_argument(
        "--lidar-range",
        "--lidar-range-m",
        dest="lidar_range_m",
        type=float,
        default=SimConfig.lidar_range_m,
        help=f"LiDAR range in metres (default {SimConfig.lidar_range_m:g}{note})",
    )


def add_max_steps_option(p: argparse.ArgumentParser, note: str = "") -> None:
    p.add_argument(
        "--max-steps",
        type=int,
        default=SimConfig.max_steps,
        help=f"episode step limit (default {SimConfig.max_steps}{note})",
    )


def add_crowd_option(p: argparse.ArgumentParser, others: str) -> None:
    """``--crowd``; ``others`` says what the reactive crowd adds in this command."""
    p.add_argument(
        "--crowd",
        choices=CROWD_MODES,
        default=SimConfig.crowd,
        help="the other people: replay (as recorded, default) or reactive (simulated from "
        f"their recorded starts and goals, making way for the robot; {others})",
    )


def add_route_option(p: argparse.ArgumentParser) -> None:
    """``--route``: evaluate with the robot routed on the static map (``SimConfig.route``)."""
    p.add_argument(
        "--route",
        action="store_true",
        help="the robot knows the static map: wherever a wall lies on the straight line to "
        "its goal, every method is shown the goal of the map's shortest path instead (scenes "
        "without a map are unchanged; trainings are never routed)",
    )


def add_detour_option(p: argparse.ArgumentParser) -> None:
    """``--no-detour``: drive ``deepmotion_plus``'s network alone (``deepmotion.models.detour``)."""
    p.add_argument(
        "--no-detour",
        action="store_true",
        help="drive deepmotion_plus's network alone, without the detour that goes round the "
        "walls its scan shows (the row deepmotion_plus@nodetour); other methods never detour",
    )


def sim_config(args: argparse.Namespace, **fields: object) -> SimConfig:
    """The simulator settings of the options above (``fields``: any others)."""
    return SimConfig(
        lidar_range_m=args.lidar_range_m,
        max_steps=args.max_steps,
        crowd=args.crowd,
        route=args.route,
        **fields,  # type: ignore[arg-type]
    )
