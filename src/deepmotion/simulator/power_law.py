"""Anticipation by time to collision: the power-law interaction of Karamouzas, Skinner and Guy.

"Universal power law governing pedestrian interactions" (PRL 113, 238701, 2014): two people
at relative position ``x = x_i - x_j`` with relative velocity ``v = v_i - v_j`` and combined
radius ``r`` (the sum of their discs' radii) will touch after the time to collision ``tau``,
the smaller root of ``|x + v tau| = r``::

    a = v.v,  b = x.v,  c = x.x - r^2,  D = b^2 - a c,  tau = (-b - sqrt(D)) / a

defined when they approach (``b < 0``), are apart (``c > 0``) and their lines meet (``D > 0``).
Their interaction energy is ``E(tau) = k / tau^2 exp(-tau / tau0)`` and the force on ``i`` is
``-grad_x E``::

    F = -k exp(-tau / tau0) / (a tau^2) (2 / tau + 1 / tau0) (v - (a x - b v) / sqrt(D))

People moving apart, or whose straight lines never bring them within ``r``, feel nothing,
however close. ``sidestep_factor`` (not in the paper, which breaks the symmetry of a perfect
head-on meeting by noise) turns that share of the braking part of the force into a step to
the agent's right, so that two people meeting exactly head on pass each other.

``head_on_sidestep`` (not in the paper either) breaks that symmetry only where it is one:
each pair's push ``F`` is joined by ``head_on_sidestep * g * F`` turned a quarter turn
anticlockwise (to the right of whoever it brakes: people step to their right, a fixed
convention), where ``g = 1 - m / r`` and ``m = sqrt(r^2 - D / a)`` is the pair's predicted
distance at closest approach (the miss distance, ``0 <= m < r`` on a collision course):
``g = 1`` on an exact line of approach, where ``F`` only brakes, fading to 0 for a grazing
course, where ``F`` already steers them apart. It needs no velocity of the agent's own (a person standing in
someone's way steps to the right of the push they feel).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PowerLawConfig:
    """Power-law parameters. ``k_m2`` (m^2, per unit mass) scales the energy, ``tau0_s`` (s)
    is the horizon beyond which interactions fade; others farther than ``sensing_m`` (centre
    distance) are ignored; each pair's acceleration is capped at ``max_accel_mps2`` (the
    force diverges as ``tau -> 0``); ``sidestep_factor`` and ``head_on_sidestep`` as in the
    module doc."""

    k_m2: float = 1.5
    tau0_s: float = 3.0
    sensing_m: float = 10.0
    max_accel_mps2: float = 20.0
    sidestep_factor: float = 0.0
    head_on_sidestep: float = 0.0


def time_to_collision(
    x_m: np.ndarray, v_mps: np.ndarray, radius_m: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``tau`` (s; inf where no collision lies ahead), ``a``, ``b`` and ``sqrt(D)`` for
    relative positions ``x_m`` (..., 2), relative velocities ``v_mps`` (..., 2) and combined
    radii ``radius_m`` (broadcast to ``x_m.shape[:-1]``); see the module doc."""
    a = np.sum(v_mps * v_mps, axis=-1)
    b = np.sum(x_m * v_mps, axis=-1)
    c = np.sum(x_m * x_m, axis=-1) - np.asarray(radius_m) ** 2
    disc = b * b - a * c
    ahead = (b < 0.0) & (c > 0.0) & (disc > 0.0) & (a > 1e-12)
    root = np.sqrt(np.where(ahead, disc, 1.0))
    # c / (-b + sqrt(D)) is (-b - sqrt(D)) / a without the cancellation.
    tau = np.where(ahead, c / np.where(ahead, root - b, 1.0), np.inf)
    return tau, a, b, root


def power_law_force(
    config: PowerLawConfig,
    xy_m: np.ndarray,
    velocity_mps: np.ndarray,
    others_xy_m: np.ndarray,
    others_velocity_mps: np.ndarray,
    others_present: np.ndarray,
    radius_sum_m: np.ndarray | float,
    *,
    weight: np.ndarray | None = None,
) -> np.ndarray:
    """Acceleration (M, 2) in m/s^2 on agents at ``xy_m`` (M, 2) moving at ``velocity_mps``
    (M, 2) from others at ``others_xy_m`` (M, P, 2) moving at ``others_velocity_mps`` (M, P, 2)
    (NaN allowed where absent) where ``others_present`` (M, P); ``radius_sum_m`` (broadcast to
    (M, P)) is each pair's combined radius, ``weight`` (M, P) scales each pair's force."""
    c = config
    x = xy_m[:, None, :] - np.nan_to_num(others_xy_m)
    v = velocity_mps[:, None, :] - np.nan_to_num(others_velocity_mps)
    radius = np.broadcast_to(np.asarray(radius_sum_m, dtype=np.float64), x.shape[:-1])
    tau, a, b, root = time_to_collision(x, v, radius)
    dist = np.linalg.norm(x, axis=-1)
    use = others_present & np.isfinite(tau) & (dist < c.sensing_m)
    tau = np.where(use, tau, 1.0)
    a = np.where(use, a, 1.0)
    scale = -c.k_m2 * np.exp(-tau / c.tau0_s) / (a * tau**2) * (2.0 / tau + 1.0 / c.tau0_s)
    bracket = v - (a[..., None] * x - b[..., None] * v) / root[..., None]
    pair = np.where(use[..., None], scale[..., None] * bracket, 0.0)  # (M, P, 2)
    size = np.linalg.norm(pair, axis=-1, keepdims=True)
    pair = pair * np.minimum(1.0, c.max_accel_mps2 / np.maximum(size, 1e-12))
    if weight is not None:
        pair = pair * weight[..., None]
    force = pair.sum(axis=1)
    if c.head_on_sidestep:
        miss = np.sqrt(np.maximum(radius**2 - root**2 / a, 0.0))
        gate = np.where(use, np.maximum(1.0 - miss / np.maximum(radius, 1e-12), 0.0), 0.0)
        # A quarter turn anticlockwise of a push against one's way is one's right.
        turned = np.stack([-pair[..., 1], pair[..., 0]], axis=-1)
        force = force + c.head_on_sidestep * (gate[..., None] * turned).sum(axis=1)
    if c.sidestep_factor:
        speed = np.linalg.norm(velocity_mps, axis=1, keepdims=True)
        heading = velocity_mps / np.maximum(speed, 1e-9)
        braking = np.maximum(-np.sum(pair * heading[:, None, :], axis=-1), 0.0).sum(axis=1)
        right = np.stack([heading[:, 1], -heading[:, 0]], axis=-1)
        force = force + (c.sidestep_factor * braking)[:, None] * right
    return force
