"""Sampling the training states of many scenes: a budget of each scene's recorded steps drawn
by difficulty, the states built for the drawn steps only and equal to those of every step,
seeded, and a run that samples trains with fewer states."""

from __future__ import annotations

import numpy as np
import pytest

from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.training.plus_data import (
    LabelConfig,
    PlusSamples,
    perturbed_samples,
    recorded_samples,
    sample_steps,
    step_difficulty,
)
from deepmotion.training.plus_train import PlusTrainConfig, _rollout_people


def _equal(a: PlusSamples, b: PlusSamples) -> None:
    for field in PlusSamples.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


def test_states_of_the_drawn_steps_are_those_of_every_step(synthetic_scene: Scene) -> None:
    config = LabelConfig()
    people = synthetic_scene.usable_people[:8]
    every = recorded_samples(synthetic_scene, people, config)
    all_steps = {p: np.arange(len(synthetic_scene.track(p)) - 1) for p in people}
    _equal(recorded_samples(synthetic_scene, people, config, all_steps), every)
    # A subset: the same states as the rows of those steps among all of them.
    some = {p: t[::3] for p, t in all_steps.items()}
    chosen = recorded_samples(synthetic_scene, people, config, some)
    rows = np.concatenate([np.nonzero(every.person_id == p)[0][t] for p, t in some.items()])
    _equal(chosen, every.take(rows))
    # Perturbed copies of the drawn steps only.
    rng = np.random.default_rng(0)
    copies = perturbed_samples(synthetic_scene, people, 2, rng, config, some)
    assert len(copies) <= 2 * sum(len(t) for t in some.values())
    assert set(zip(copies.person_id, copies.frame, strict=True)) <= set(
        zip(chosen.person_id, chosen.frame, strict=True)
    )


def test_steps_are_drawn_by_difficulty_and_seeded(synthetic_scene: Scene) -> None:
    difficulty = {1: np.full(500, 3.0), 2: np.full(500, 1.0)}
    drawn = sample_steps(difficulty, 200, np.random.default_rng(0))
    again = sample_steps(difficulty, 200, np.random.default_rng(0))
    assert all(np.array_equal(drawn[p], again[p]) for p in difficulty)
    assert len(drawn[1]) + len(drawn[2]) == 200
    assert len(drawn[1]) > 1.8 * len(drawn[2])  # three times the weight, drawn ~3x as often
    assert all(np.all(np.diff(t) > 0) for t in drawn.values())  # sorted, no step twice
    # A budget larger than the steps keeps every step.
    every = sample_steps(difficulty, 5000, np.random.default_rng(1))
    assert all(np.array_equal(every[p], np.arange(500)) for p in difficulty)
    # The difficulty of real states: 1, +1 near somebody, +1 turning from the goal bearing.
    scores = step_difficulty(
        synthetic_scene, synthetic_scene.usable_people, LabelConfig(), near_gap_m=0.5, turn_deg=15
    )
    values = np.concatenate(list(scores.values()))
    assert set(np.unique(values)) <= {1.0, 2.0, 3.0} and (values > 1).any()


def test_rollout_people_are_drawn_per_round_and_the_settings_checked() -> None:
    people = {"a": list(range(50)), "b": [1, 2]}
    config = PlusTrainConfig(rollout_people_per_scene=10)
    seed = np.random.SeedSequence(7)
    first = _rollout_people(people, config, seed, 1)
    assert len(first["a"]) == 10 and first["b"] == [1, 2]
    assert first == _rollout_people(people, config, seed, 1)  # the same round: the same people
    assert first != _rollout_people(people, config, seed, 2)  # another round: others
    assert _rollout_people(people, PlusTrainConfig(), seed, 1) is people
    for name in ("recorded_per_scene", "rollout_people_per_scene"):
        with pytest.raises(DeepMotionError, match=name):
            PlusTrainConfig(**{name: 0})
