"""Choose a trained ``deepmotion_plus``'s decision settings on validation scenes, by a rule
written down before: ``deepmotion decide``.

Every candidate (the product of the values given for each decision setting, with the fixed
ones) drives the checkpoint in closed loop on the same people of the validation scenes;
``human_replay`` on the same people gives the recorded people's contacts. The rule
(:class:`DecisionRule`): among the candidates whose median pace lies in ``pace_band``, whose
share of goals reached is at least ``min_goals`` and whose contacts at 0.2 m are at most
``contact_factor`` times the recorded people's (or ``contact_floor`` per episode where theirs is
lower), the lowest mean DTW; if none passes, the lowest mean DTW, and the choice says so. A
scene holding test people of the checkpoint's split is refused: a setting is never chosen on
a test scene or test people.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from deepmotion.data.scene import Scene
from deepmotion.data.split import Split
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.runner import evaluate
from deepmotion.pipeline.evaluate import EvaluateRequest, plan_evaluate
from deepmotion.simulator.config import SimConfig
from deepmotion.training.run_folder import torch_threads


@dataclass(frozen=True)
class DecisionRule:
    """What a candidate must reach to be chosen (the leave-one-out's targets)."""

    pace_band: tuple[float, float] = (0.85, 1.15)  # the median of robot steps / person steps
    min_goals: float = 0.99  # share of episodes that reach the goal
    contact_factor: float = 2.0  # contacts at 0.2 m at most this times the people's ...
    contact_floor: float = 0.02  # ... or this many per episode where theirs is lower

    def contact_limit(self, people_contacts: float) -> float:
        return max(self.contact_factor * people_contacts, self.contact_floor)

    def passes(self, figures: Mapping[str, float], people_contacts: float) -> bool:
        low, high = self.pace_band
        return (
            low <= figures["pace"] <= high
            and figures["goals"] >= self.min_goals
            and figures["contacts_close"] <= self.contact_limit(people_contacts)
        )


def candidates(
    grid: Mapping[str, Sequence[Any]], fixed: Mapping[str, Any] | None = None
) -> list[dict[str, Any]]:
    """Every combination of ``grid``'s values (in the order given), each with ``fixed``."""
    names = list(grid)
    overlap = sorted(set(names) & set(fixed or {}))
    if overlap:
        raise DeepMotionError(f"{', '.join(overlap)}: both a --grid and a fixed --plus-setting")
    if any(len(values) == 0 for values in grid.values()):
        raise DeepMotionError("every --grid setting needs at least one value")
    return [
        {**(fixed or {}), **dict(zip(names, values, strict=True))}
        for values in itertools.product(*(grid[n] for n in names))
    ]


def _figures(summary: Mapping[str, Any]) -> dict[str, float]:
    return {
        "dtw": float(summary["dtw"]),
        "pace": float(summary["pace"]),
        "goals": float(summary["target"]),
        "contacts_close": float(summary["collisions_close"]),
        "n": int(summary["n"]),
    }


def _refuse_test_scenes(split: Split | None, scenes: Sequence[Scene], checkpoint: str) -> None:
    """A one-line error if a scene given holds test people of the checkpoint's split."""
    if split is None:
        return
    tested = {scene for scene, _ in split.test}
    bad = sorted(s.name for s in scenes if s.name in tested)
    if bad:
        raise DeepMotionError(
            f"{', '.join(bad)}: holds test people of this checkpoint's split; choose its "
            "settings on validation scenes (its split.json names them)",
            file=checkpoint,
        )


def decide(
    checkpoint: str,
    scenes: list[Scene],
    grid: Mapping[str, Sequence[Any]],
    *,
    fixed: Mapping[str, Any] | None = None,
    rule: DecisionRule | None = None,
    test_people: int | None = None,
    seed: int = 0,
    sim: SimConfig | None = None,
    on_candidate: Callable[[dict], None] | None = None,
) -> dict[str, Any]:
    """Evaluate every candidate on ``scenes`` (every person, or a seeded ``test_people`` of
    them) and choose by ``rule``; returns the record ``deepmotion decide`` writes."""
    rule = rule or DecisionRule()
    sim = sim or SimConfig()
    options = candidates(grid, fixed)
    people_request = EvaluateRequest(
        checkpoints=(checkpoint,), methods=("human_replay",), split_side="all",
        test_people=test_people, seed=seed, sim=sim,
    )  # fmt: skip
    base = plan_evaluate(people_request, scenes)
    _refuse_test_scenes(base.split, scenes, checkpoint)  # the checkpoint's split
    with torch_threads(1):
        replay_row = next(r for r in base.rows if r.kind == "method")
        people = evaluate(replay_row.method, scenes, base.people, sim, seed=seed)
        people_contacts = float(people.summary["collisions_close"])
        rows = []
        for settings in options:
            request = EvaluateRequest(
                checkpoints=(checkpoint,), split_side="all", test_people=test_people,
                seed=seed, sim=sim, decision=tuple(settings.items()),
            )  # fmt: skip
            row = plan_evaluate(request, scenes).rows[0]
            figures = _figures(evaluate(row.method, scenes, base.people, sim, seed=seed).summary)
            rows.append({"settings": settings, **figures,
                         "passes": rule.passes(figures, people_contacts)})  # fmt: skip
            if on_candidate is not None:
                on_candidate(rows[-1])
    passing = [r for r in rows if r["passes"]]
    chosen = min(passing or rows, key=lambda r: r["dtw"])
    return {
        "command": "decide",
        "checkpoint": checkpoint,
        "scenes": sorted(base.people),
        "people": {scene: list(ids) for scene, ids in base.people.items()},
        "rule": asdict(rule),
        "people_contacts_close": people_contacts,
        "contact_limit": rule.contact_limit(people_contacts),
        "candidates": rows,
        "chosen": chosen["settings"],
        "chosen_by": "rule" if passing else "lowest mean DTW (no candidate passes the rule)",
    }
