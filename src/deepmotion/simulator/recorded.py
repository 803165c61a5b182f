"""The people's own recorded tracks scored as episodes (the ``human_replay`` row).

The path is the track itself (so SPD = DTW = 0 exactly). Gaps, people contacts and wall
contacts follow the simulator's rules (:mod:`deepmotion.simulator.accounting`), at the track's
own frames: the wall contacts are the recorded moves the wall stop would have stopped, counted
once per uninterrupted stretch. An episode ends at ``"goal"`` unless the track is longer than
the step limit (``"timeout"``; the whole track is still kept as the path).

With ``SimConfig(crowd="reactive")`` the others are the reactive crowd, which reacts to the
replayed person: the robot is put on the track's positions one step after the other
(``ReplayBatch.step_to``; step ``t`` is the track's ``t``-th position, at its frame when the
track has no gaps, as in every ETH and UCY scene), and the gaps, contacts and the disturbance
are the simulator's, among the simulated people.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from deepmotion.data.scene import Scene, Track
from deepmotion.simulator.accounting import (
    END_GOAL,
    END_TIMEOUT,
    EpisodeRecord,
    Nearby,
    PeopleContacts,
    WallEvents,
    nearest_gap_m,
    people_nearby,
    smallest_gap_m,
)
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.crowd import CrowdConfig
from deepmotion.simulator.replay import ReplayBatch, check_episode_people
from deepmotion.simulator.walls import wall_stop


def _row(near: Nearby, t: int) -> Nearby:
    """Step ``t`` of a track's (T, P) :class:`Nearby` as a batch of one episode."""
    return Nearby(*(getattr(near, f.name)[t : t + 1] for f in dataclasses.fields(near)))


def _recorded_wall_stops(scene: Scene, track: Track, config: SimConfig) -> np.ndarray:
    """(T - 1,) the recorded moves of ``track`` the wall stop would have stopped."""
    move = np.diff(track.xy_m, axis=0)
    length = np.linalg.norm(move, axis=1)
    direction = move / np.maximum(length, 1e-12)[:, None]
    _, blocked = wall_stop(
        scene.obstacle_map, track.xy_m[:-1], direction, length, margin_m=config.wall_margin_m
    )
    return blocked


def recorded_episodes(
    scene: Scene,
    person_ids: Sequence[int],
    config: SimConfig | None = None,
    *,
    crowd_model: CrowdConfig | None = None,
) -> list[EpisodeRecord]:
    """One record per person of ``person_ids``: their recorded track, scored (module doc);
    ``crowd_model`` sets the simulated crowd's parameters (default: its mode's,
    :func:`deepmotion.simulator.crowd_models.crowd_model_of`)."""
    config = config or SimConfig()
    tracks = check_episode_people(scene, person_ids)
    if config.simulated_crowd:
        return _in_reactive_crowd(scene, tracks, config, crowd_model)
    out = []
    for track in tracks:
        pid = track.person_id
        n = len(track)
        near = people_nearby(scene, track.frames, track.xy_m, np.full(n, pid), config)
        contacts = PeopleContacts(1)
        for t in range(n):
            contacts.update(np.zeros(1, np.int64), _row(near, t))
        blocked = _recorded_wall_stops(scene, track, config)
        walls = WallEvents(1)
        for t in range(n - 1):
            walls.update(np.zeros(1, np.int64), blocked[t : t + 1])
        gaps = nearest_gap_m(near.gap_m)
        steps = n - 1
        out.append(
            EpisodeRecord(
                scene=scene.name,
                person_id=int(pid),
                path_xy_m=track.xy_m.copy(),
                human_xy_m=track.xy_m.copy(),
                contacts=int(contacts.body.count[0]),
                wall_contacts=int(walls.count[0]),
                min_gap_m=smallest_gap_m(gaps),
                end=END_GOAL if steps <= config.max_steps else END_TIMEOUT,
                steps=steps,
                gaps_m=gaps,
                close_contacts=int(contacts.close.count[0]),
            )
        )
    return out


def _in_reactive_crowd(
    scene: Scene, tracks: list[Track], config: SimConfig, crowd_model: CrowdConfig | None
) -> list[EpisodeRecord]:
    """The recorded tracks driven through the simulator among the reactive crowd."""
    steps = np.array([len(t) - 1 for t in tracks])
    longest = int(steps.max())
    # No step limit and no goal check: every episode runs along its whole track.
    sim = dataclasses.replace(config, max_steps=max(longest, 1))
    ids = [t.person_id for t in tracks]
    batch = ReplayBatch(scene, ids, sim, crowd_model=crowd_model, end_at_goal=False)
    blocked = np.zeros((len(tracks), max(longest, 1)), dtype=bool)
    for i, track in enumerate(tracks):
        blocked[i, : steps[i]] = _recorded_wall_stops(scene, track, config)
    for t in range(longest):
        if batch.done:
            break
        xy = np.array([track.xy_m[min(t + 1, len(track) - 1)] for track in tracks])
        batch.step_to(xy, blocked[:, t], reached=steps == t + 1)
    records = batch.records()
    for record in records:
        if record.steps > config.max_steps:
            record.end = END_TIMEOUT
    return records
