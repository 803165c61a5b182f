"""Drive a policy through every test episode of the replay simulator and score the records.

``run_episodes`` steps all episodes of a scene together (one ``policy.act`` per step for the
whole batch). ``evaluate_policy`` does it for every scene of a split and summarises the metrics.
A policy with ``replays_recording = True`` (:class:`HumanReplayPolicy`) is not simulated: its
records are the people's recorded tracks scored with the simulator's contact conventions.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.metrics import count_contact_events, summarize
from deepmotion.simulator.policy import Policy
from deepmotion.simulator.replay import (
    END_GOAL,
    END_TIMEOUT,
    EpisodeRecord,
    ReplayBatch,
    SimConfig,
    people_gaps_m,
)
from deepmotion.training.split import Split


def run_episodes(
    policy: Policy,
    scene: Scene,
    person_ids: Sequence[int] | np.ndarray,
    sim_config: SimConfig | None = None,
    *,
    on_step: Callable[[int], None] | None = None,
) -> list[EpisodeRecord]:
    """One episode per person of ``person_ids`` in ``scene``, all stepped together.

    ``on_step(n_active)`` is called after every simulator step (for progress bars).
    """
    config = sim_config or SimConfig()
    ids = [int(p) for p in person_ids]
    if not ids:
        return []
    if getattr(policy, "replays_recording", False):
        return replay_recorded(scene, ids, config)
    batch = ReplayBatch(scene, ids, config)
    policy.reset(batch.n)
    obs = batch.reset()
    while not batch.done:
        obs = batch.step(policy.act(obs))
        if on_step is not None:
            on_step(int(batch.active.sum()))
    return batch.records()


def replay_recorded(
    scene: Scene, person_ids: Sequence[int], config: SimConfig | None = None
) -> list[EpisodeRecord]:
    """Records of the people's own recorded tracks, scored like simulated episodes.

    The path is the track itself (so SPD = DTW = 0 exactly). Gaps and people contacts use the
    simulator's conventions (centre distance minus both radii; a contact lasting several steps
    counts once per person), at the track's own frames. Wall contacts are the recorded moves the
    simulator's wall stop would have blocked (``ReplayBatch.wall_stop``), counted once per
    uninterrupted stretch. The episode ends at ``"goal"`` unless the track is longer than the
    step limit (``"timeout"``; the whole track is still kept as the path).
    """
    config = config or SimConfig()
    if not person_ids:
        return []
    batch = ReplayBatch(scene, list(person_ids), config)  # validates ids, builds the walls
    out = []
    for pid in person_ids:
        track = scene.track(pid)
        ids, gap = people_gaps_m(scene, track.frames, track.xy_m, np.full(len(track), pid), config)
        nearest = gap.min(axis=1) if gap.shape[1] else np.full(len(track), np.inf)
        contacts = count_contact_events(gap <= 0, ids)
        move = np.diff(track.xy_m, axis=0)
        length = np.linalg.norm(move, axis=1)
        direction = move / np.maximum(length, 1e-12)[:, None]
        _, blocked = batch.wall_stop(track.xy_m[:-1], direction, length)
        blocked &= length > 0
        wall = int(np.sum(blocked & ~np.concatenate([[False], blocked[:-1]])))
        steps = len(track) - 1
        gaps = np.maximum(nearest, 0.0)
        out.append(
            EpisodeRecord(
                scene=scene.name,
                person_id=int(pid),
                path_xy_m=track.xy_m.copy(),
                human_xy_m=track.xy_m.copy(),
                contacts=contacts,
                wall_contacts=wall,
                min_gap_m=float(gaps.min()) if np.isfinite(gaps.min()) else float("inf"),
                end=END_GOAL if steps <= config.max_steps else END_TIMEOUT,
                steps=steps,
                gaps_m=gaps,
            )
        )
    return out


def test_people(
    scenes: Sequence[Scene], people: Split | Mapping[str, Sequence[int]]
) -> dict[str, list[int]]:
    """Person ids per scene name: a split's test side, or a mapping given directly."""
    names = {s.name for s in scenes}
    if isinstance(people, Split):
        chosen = {name: people.people("test", name) for name in names}
        if not any(chosen.values()):
            raise DeepMotionError(
                "the split has no test people in the given scenes "
                f"({', '.join(sorted(names))}); was it made for other data?"
            )
        return chosen
    unknown = set(people) - names
    if unknown:
        raise DeepMotionError(f"no scene named {sorted(unknown)} among {sorted(names)}")
    return {name: [int(p) for p in people.get(name, [])] for name in names}


@dataclass
class Evaluation:
    """Records and summary of one method: ``summary`` is the results.json entry."""

    key: str
    records: list[EpisodeRecord]
    summary: dict
    seconds: float
    extra: dict = field(default_factory=dict)


def evaluate_policy(
    policy: Policy,
    scenes: Sequence[Scene],
    people: Split | Mapping[str, Sequence[int]],
    sim_config: SimConfig | None = None,
    *,
    key: str | None = None,
    seed: int = 0,
    n_resamples: int = 2000,
    on_step: Callable[[int], None] | None = None,
) -> Evaluation:
    """Run ``policy`` on every test person of ``scenes`` and summarise (SPEC section 4).

    ``people`` is a :class:`Split` (its test side is used) or ``{scene name: [ids]}``.
    The bootstrap intervals are seeded with ``seed``. ``seconds`` is the wall time taken.
    """
    chosen = test_people(scenes, people)
    start = time.perf_counter()
    records: list[EpisodeRecord] = []
    for scene in sorted(scenes, key=lambda s: s.name):
        records += run_episodes(policy, scene, chosen[scene.name], sim_config, on_step=on_step)
    seconds = time.perf_counter() - start
    summary = summarize(records, seed=seed, n_resamples=n_resamples)
    summary["seconds"] = round(seconds, 3)
    return Evaluation(key=key or policy.name, records=records, summary=summary, seconds=seconds)
