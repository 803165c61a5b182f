"""Groups that keep together: the recorded spacing of each annotated group member and the
attraction that holds a simulated member within it (``CrowdConfig.group_attraction_per_s2``,
off by default).

A person of an annotated group (``Scene.groups``) walks, in the recording, at some distance
from the centroid of their group (the members annotated at the same frame, themselves
included): :func:`recorded_spacing_m` is the median of that distance over the frames where
at least one companion is annotated with them. In the simulated crowd, a member farther than
that from the centroid of themselves and their present companions (the robot included when it
counts in the group, ``CrowdConfig.robot_in_group``) is pulled towards it,
:func:`group_attraction`, by ``gain * (distance - spacing)``: nothing within the recorded
spacing, a spring beyond it (after Moussaïd et al. 2010, "The walking behaviour of pedestrian
social groups", whose attraction to the group's centre acts beyond a threshold distance).
"""

from __future__ import annotations

import numpy as np

from deepmotion.data.scene import Scene


def recorded_spacing_m(scene: Scene, ids: np.ndarray, group: np.ndarray) -> np.ndarray:
    """(M,) each person's recorded distance to their group's centroid (median over the frames
    where a companion is annotated with them); NaN for people in no group of two or more
    (``ids`` (M,) person ids, ``group`` (M,) their group index, -1: none)."""
    spacing = np.full(len(ids), np.nan)
    for g in np.unique(group[group >= 0]):
        members = np.nonzero(group == g)[0]
        if len(members) < 2:
            continue
        tracks = [scene.tracks[int(ids[m])] for m in members]
        frames = np.unique(np.concatenate([t.frames for t in tracks]))
        xy = np.full((len(members), len(frames), 2), np.nan)
        for k, track in enumerate(tracks):
            xy[k, np.searchsorted(frames, track.frames)] = track.xy_m
        here = np.isfinite(xy[..., 0])  # (G, F)
        count = here.sum(axis=0)
        centroid = np.nansum(xy, axis=0) / np.maximum(count, 1)[:, None]
        distance = np.linalg.norm(xy - centroid[None], axis=-1)
        for k, m in enumerate(members):
            together = here[k] & (count >= 2)
            if together.any():
                spacing[m] = float(np.median(distance[k, together]))
    return spacing


def group_attraction(
    xy_m: np.ndarray,
    others_xy_m: np.ndarray,
    companions: np.ndarray,
    spacing_m: np.ndarray,
    gain_per_s2: float,
) -> np.ndarray:
    """(M, 2) the pull on M people at ``xy_m`` (M, 2) towards the centroid of themselves and
    their ``companions`` (M, L) among ``others_xy_m`` (M, L, 2): ``gain_per_s2`` times how far
    beyond ``spacing_m`` (M,) (NaN: none) the centroid lies, along the way to it (m/s^2)."""
    n = companions.sum(axis=1)
    summed = np.where(companions[..., None], np.nan_to_num(others_xy_m), 0.0).sum(axis=1)
    centroid = (xy_m + summed) / (1 + n)[:, None]
    offset = centroid - xy_m
    distance = np.linalg.norm(offset, axis=1)
    excess = np.where((n > 0) & np.isfinite(spacing_m), distance - spacing_m, 0.0)
    pull = gain_per_s2 * np.maximum(excess, 0.0) / np.maximum(distance, 1e-9)
    return pull[:, None] * offset
