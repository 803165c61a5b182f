"""The social force model: one definition of its forces, for the robot and for the people.

The ``sfm`` baseline (:class:`deepmotion.evaluation.baselines.SocialForcePolicy`) drives the
robot with :func:`social_force`; the reactive crowd (:mod:`deepmotion.simulator.crowd`) drives
every simulated person with the same function. Force on an agent at ``x`` moving at ``v``::

    kappa (v0 e_goal - v)
    + sum over the others j:  A exp((d - |x - x_j|) / B) w(phi_j) n_j
    + the same form for the nearest static-obstacle point (A_obs, B_obs, d_obs)
    + sidestep * sum over the others ahead: A exp((d - |x - x_j|) / B) cos(phi_j) s_j r

with ``w = lambda + (1 - lambda)(1 + cos phi) / 2``, phi the angle between the agent's heading
and the direction to the other, ``n`` the unit vector from the other to the agent, ``r`` the
agent's right (its heading turned by -90 degrees) and ``s_j = +1`` when the other is dead
ahead or on the agent's left, ``-1`` when on its right. The last term (0 for the ``sfm``
baseline) breaks the symmetry of a head-on encounter, in which the plain model only brakes:
each agent steps aside, to the side away from the other, to its right when the other is dead
ahead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class SocialForceConfig:
    """Social force parameters. Times in s, lengths in m, accelerations in m/s^2.

    People terms are Ferrer et al.'s published values. The obstacle terms are not published;
    ours (fixed, chosen so that the robot keeps about a body radius from walls without being
    deflected by walls several metres away) are ``obstacle_a_mps2 = 10``, ``obstacle_b_m = 0.2``,
    ``obstacle_d_m = 0.2`` (the robot's radius; an obstacle point has no extent), applied to the
    single nearest obstacle point with the same anisotropy as for people.
    """

    kappa_per_s: float = 2.3
    person_a_mps2: float = 2.66
    person_b_m: float = 0.79
    person_d_m: float = 0.4
    anisotropy_lambda: float = 0.59
    obstacle_a_mps2: float = 10.0
    obstacle_b_m: float = 0.2
    obstacle_d_m: float = 0.2
    # Speeds are capped at this multiple of v0 (and by the simulator's 2.5 m/s).
    max_speed_factor: float = 1.3
    substeps: int = 4
    # People beyond this centre distance exert no force (their exp term is < 1e-5 of A).
    cutoff_m: float = 10.0


def anisotropy(lam: float, heading: np.ndarray, to_other: np.ndarray) -> np.ndarray:
    """w(phi) for unit headings (N, 2) and unit directions to the others (N, ..., 2)."""
    extra = (1,) * (to_other.ndim - heading.ndim)
    cos_phi = np.sum(heading.reshape(heading.shape[:1] + extra + (2,)) * to_other, axis=-1)
    return lam + (1.0 - lam) * (1.0 + cos_phi) / 2.0


def social_force(
    config: SocialForceConfig,
    xy_m: np.ndarray,
    velocity_mps: np.ndarray,
    goal_xy_m: np.ndarray,
    v0_mps: np.ndarray,
    people_xy_m: np.ndarray,
    people_present: np.ndarray,
    tree: cKDTree | None,
    *,
    people_d_m: np.ndarray | None = None,
    people_weight: np.ndarray | None = None,
    sidestep: float = 0.0,
    wall_cutoff_m: float | None = None,
) -> np.ndarray:
    """Acceleration (N, 2) in m/s^2 on agents at ``xy_m`` (N, 2) moving at ``velocity_mps``
    towards ``goal_xy_m`` (N, 2) at preferred speeds ``v0_mps`` (N,), among others at
    ``people_xy_m`` (N, P, 2) (NaN allowed where absent) where ``people_present`` (N, P), and
    the static obstacle points of ``tree`` (None: no walls). See the module docstring.

    ``people_d_m`` (N, P) gives each pair its own ``d`` (default ``config.person_d_m``);
    ``people_weight`` (N, P) scales each pair's repulsion (default 1: people in a group mind
    each other less); ``sidestep`` weighs the sidestep term (0: the plain model); ``wall_cutoff_m`` ignores
    obstacle points farther than that (None: always the nearest one, however far).
    """
    c = config
    to_goal = goal_xy_m - xy_m
    e_goal = to_goal / np.maximum(np.linalg.norm(to_goal, axis=1, keepdims=True), 1e-9)
    force = c.kappa_per_s * (v0_mps[:, None] * e_goal - velocity_mps)
    speed = np.linalg.norm(velocity_mps, axis=1, keepdims=True)
    heading = np.where(speed > 1e-6, velocity_mps / np.maximum(speed, 1e-9), e_goal)

    if people_xy_m.shape[1]:
        away = xy_m[:, None, :] - np.nan_to_num(people_xy_m)  # (N, P, 2), other -> agent
        dist = np.linalg.norm(away, axis=-1)
        use = people_present & (dist < c.cutoff_m) & (dist > 1e-9)
        n = away / np.maximum(dist, 1e-9)[..., None]
        lam = c.anisotropy_lambda
        cos_phi = np.sum(heading[:, None, :] * -n, axis=-1)  # > 0: the other is ahead
        w = lam + (1.0 - lam) * (1.0 + cos_phi) / 2.0
        d = c.person_d_m if people_d_m is None else people_d_m
        mag = np.where(use, c.person_a_mps2 * np.exp((d - dist) / c.person_b_m), 0.0)
        if people_weight is not None:
            mag = mag * people_weight
        force += np.sum((mag * w)[..., None] * n, axis=1)
        if sidestep:
            # n . right, with right = (h_y, -h_x): >= 0 when the other is ahead or on the left.
            n_right = n[..., 0] * heading[:, None, 1] - n[..., 1] * heading[:, None, 0]
            side = np.where(n_right >= 0.0, 1.0, -1.0)
            lateral = (sidestep * mag * np.maximum(cos_phi, 0.0) * side).sum(axis=1)  # (N,)
            force += lateral[:, None] * np.stack([heading[:, 1], -heading[:, 0]], axis=-1)

    if tree is not None and len(xy_m):
        if wall_cutoff_m is None:
            dist, idx = tree.query(xy_m)
        else:
            dist, idx = tree.query(xy_m, distance_upper_bound=wall_cutoff_m)
        near = np.isfinite(dist)
        idx = np.where(near, idx, 0)
        away = xy_m - tree.data[idx]
        n = away / np.maximum(np.where(near, dist, 1.0), 1e-9)[:, None]
        w = anisotropy(c.anisotropy_lambda, heading, -n)
        mag = np.where(
            near,
            c.obstacle_a_mps2
            * np.exp((c.obstacle_d_m - np.where(near, dist, 0.0)) / c.obstacle_b_m),
            0.0,
        )
        force += (mag * w)[:, None] * n
    return force
