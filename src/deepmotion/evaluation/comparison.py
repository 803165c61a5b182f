"""Comparisons between rows on the same episodes: paired differences to ``straight_line`` and
the interaction subset.

- **Paired difference.** For every episode both rows ran (the same scene and person), the
  row's DTW (SPD) minus the reference's; its mean and a seeded 95 % percentile bootstrap
  interval over episodes (the episodes are resampled, each keeping both of its values: a
  paired bootstrap). An interval below 0 says the row is reliably better than the reference on
  these people; identical rows give exactly 0 and ``[0, 0]``.
- **Interaction subset.** The episodes whose *recorded* person came within ``within_m`` (1 m
  by default, centre distance) of somebody else present at the same annotated frame: the
  situations in which there was somebody to avoid. It depends on the recording only, so it is
  the same set of episodes for every row.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.metrics import bootstrap_ci, dtw, spd, summarize
from deepmotion.simulator.accounting import EpisodeRecord, people_nearby
from deepmotion.simulator.config import SimConfig

REFERENCE = "straight_line"
PAIRED_METRICS = ("dtw", "spd")
INTERACTION_M = 1.0

EpisodeKey = tuple[str, int]


def episode_key(record: EpisodeRecord) -> EpisodeKey:
    return (record.scene, int(record.person_id))


def _values(records: Sequence[EpisodeRecord], metric: str) -> dict[EpisodeKey, float]:
    fn = {"dtw": dtw, "spd": spd}[metric]
    return {episode_key(r): fn(r.path_xy_m, r.human_xy_m) for r in records}


def paired_difference(
    records: Sequence[EpisodeRecord],
    reference: Sequence[EpisodeRecord],
    *,
    metrics: Sequence[str] = PAIRED_METRICS,
    seed: int = 0,
    n_resamples: int = 2000,
) -> dict:
    """``records`` minus ``reference`` episode by episode: ``{"n", METRIC: mean, "ci95":
    {METRIC: [low, high]}}`` for each of ``metrics`` (``dtw`` in m, ``spd`` in m²).

    Every episode of ``records`` must be among ``reference``'s (same scene and person); the
    bootstrap resamples the episodes (``numpy.random.default_rng(seed + i)`` for metric ``i``).
    """
    unknown = [m for m in metrics if m not in PAIRED_METRICS]
    if unknown:
        raise DeepMotionError(f"paired_difference: expected metrics among {PAIRED_METRICS}")
    keys = [episode_key(r) for r in records]
    if len(set(keys)) != len(keys):
        raise DeepMotionError("paired_difference: an episode (scene, person) appears twice")
    out: dict = {"n": len(keys), "ci95": {}}
    for offset, metric in enumerate(metrics):
        mine, theirs = _values(records, metric), _values(reference, metric)
        missing = [k for k in keys if k not in theirs]
        if missing:
            raise DeepMotionError(
                f"paired_difference: the reference has no episode for {missing[:3]}; expected "
                "both rows run on the same people"
            )
        diff = np.array([mine[k] - theirs[k] for k in keys])
        out[metric] = float(diff.mean()) if len(diff) else float("nan")
        out["ci95"][metric] = list(bootstrap_ci(diff, seed=seed + offset, n_resamples=n_resamples))
    return out


def interaction_people(
    scene: Scene, person_ids: Iterable[int], *, within_m: float = INTERACTION_M
) -> list[int]:
    """The people of ``person_ids`` whose recorded track comes within ``within_m`` (centre
    distance, m) of somebody else present at one of the track's frames, in the given order."""
    chosen = []
    config = SimConfig()
    for pid in person_ids:
        track = scene.track(int(pid))
        near = people_nearby(scene, track.frames, track.xy_m, np.full(len(track), int(pid)), config)
        if near.centre_m.size and float(near.centre_m.min()) <= within_m:
            chosen.append(int(pid))
    return chosen


def interaction_episodes(
    scenes: Sequence[Scene],
    records: Sequence[EpisodeRecord],
    *,
    within_m: float = INTERACTION_M,
) -> set[EpisodeKey]:
    """The episodes of ``records`` (any row's: the subset depends on the recording only) that
    belong to the interaction subset (:func:`interaction_people`)."""
    by_name = {s.name: s for s in scenes}
    wanted: dict[str, list[int]] = {}
    for r in records:
        if r.scene not in by_name:
            raise DeepMotionError(f"no scene named {r.scene!r} among {sorted(by_name)}")
        wanted.setdefault(r.scene, []).append(int(r.person_id))
    return {
        (name, pid)
        for name, ids in wanted.items()
        for pid in interaction_people(by_name[name], ids, within_m=within_m)
    }


def compare_rows(
    records_by_key: Mapping[str, Sequence[EpisodeRecord]],
    interaction: set[EpisodeKey],
    *,
    reference: str = REFERENCE,
    within_m: float = INTERACTION_M,
    seed: int = 0,
    n_resamples: int = 2000,
) -> dict[str, dict]:
    """What every row adds to its results entry: ``vs_straight_line`` (the paired difference to
    the ``reference`` row, when it is there) and ``interaction`` (the row's summary on the
    interaction subset, with its own paired difference: ``{"within_m", "n", metrics...,
    "ci95", "vs_straight_line"}``; ``{"within_m", "n": 0}`` when the subset is empty)."""
    ref = records_by_key.get(reference)
    ref_subset = [r for r in ref if episode_key(r) in interaction] if ref is not None else None
    tag = f"vs_{reference}"
    out: dict[str, dict] = {}
    for key, records in records_by_key.items():
        extra: dict = {}
        if ref is not None:
            extra[tag] = paired_difference(records, ref, seed=seed, n_resamples=n_resamples)
        subset = [r for r in records if episode_key(r) in interaction]
        sub: dict = {"within_m": within_m, "n": len(subset)}
        if subset:
            sub.update(summarize(subset, seed=seed, n_resamples=n_resamples))
            if ref_subset is not None:
                sub[tag] = paired_difference(subset, ref_subset, seed=seed, n_resamples=n_resamples)
        extra["interaction"] = sub
        out[key] = extra
    return out


def add_comparisons(
    summaries: Mapping[str, dict],
    records_by_key: Mapping[str, Sequence[EpisodeRecord]],
    scenes: Sequence[Scene],
    *,
    reference_records: Sequence[EpisodeRecord] | None = None,
    seed: int = 0,
    n_resamples: int = 2000,
) -> set[EpisodeKey]:
    """Add :func:`compare_rows`'s entries to each row's summary (in place) and return the
    interaction subset. The reference is the ``straight_line`` row of ``records_by_key``, or
    ``reference_records`` (run on the same people) when the table has no such row."""
    rows = dict(records_by_key)
    if REFERENCE not in rows and reference_records is not None:
        rows[REFERENCE] = reference_records
    first = next(iter(rows.values()), [])
    interaction = interaction_episodes(scenes, first)
    extras = compare_rows(rows, interaction, seed=seed, n_resamples=n_resamples)
    for key, summary in summaries.items():
        summary.update(extras[key])
    return interaction
