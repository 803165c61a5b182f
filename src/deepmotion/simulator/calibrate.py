"""How far the reactive crowd is from the recording: the whole scene simulated, nobody replaced.

:func:`calibrate` simulates every person of a scene with :mod:`deepmotion.simulator.crowd`
(``crowd="reactive"``, the social force model) or :mod:`deepmotion.simulator.orca_crowd`
(``crowd="orca"``) (one crowd from the scene's first annotated frame to the last, nobody
replaced, no robot) and compares it with the recording:

* ``mean_error_m``: the mean distance between each simulated person and their recorded
  position at the same time, over every recorded position of every person (the recorded track
  linearly interpolated at the simulator's frames, for people annotated on other frames than
  the scene's first; a person who has left at the goal counts where they left);
* ``final_error_m``: the same at each person's recorded last frame, averaged over the people;
* ``reached``: the share of people who left at their goal (the others left ``overtime_s``
  after their recorded end, or were still there when the simulation stopped);
* ``time_ratio``: among those, the mean of simulated time to the goal over recorded duration;
* ``contacts_per_person``: contact events between simulated people (centres within
  ``person_d_m``, 0.4 m; a contact lasting several steps counts once per pair) per person, and
  ``recorded_contacts_per_person``, the same rule on the recording's annotated frames;
* ``group_spacing_error_m``: over every pair of companions (an annotated group,
  ``Scene.groups``) and every frame both are there, the mean of |simulated distance - recorded
  distance| between them: how well the groups keep together (NaN: no pair);
* ``free_error_m``: ``mean_error_m`` of walkers who ignore each other (the same simulation with
  no people forces; for ORCA with no neighbours, the walls still avoided), the reference the
  interactions should beat.

:func:`tune` scores a grid of parameters on training scenes (:data:`TUNING_GRID`,
:data:`POWER_LAW_GRID` or :data:`ORCA_GRID`, :func:`default_grid`): the setting
closest to the recording (lowest mean ``mean_error_m`` over the scenes) among those whose
simulated people touch no more often than the recorded ones (``contacts_per_person <=
recorded_contacts_per_person`` on every scene).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.constants import SIMULATED_CROWDS
from deepmotion.simulator.crowd import GONE, CrowdConfig, SimulatedCrowd, plan_crowd
from deepmotion.simulator.crowd_models import crowd_model_of, new_crowd
from deepmotion.simulator.error_parts import (
    ErrorParts,
    error_parts,
    person_offsets,
    recorded_at,
    straight_line_history,
)
from deepmotion.simulator.orca_crowd import OrcaConfig


@dataclass(frozen=True)
class Calibration:
    """One scene's calibration figures (module doc); lengths in m."""

    scene: str
    people: int
    mean_error_m: float
    final_error_m: float
    reached: float
    time_ratio: float
    contacts_per_person: float
    recorded_contacts_per_person: float
    free_error_m: float
    # The mean over every pair of companions (an annotated group) and every frame both are
    # there of |simulated distance - recorded distance| between them (NaN: no pair).
    group_spacing_error_m: float = float("nan")

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


class _ContactEvents:
    """Contact events between the people of one crowd: a pair touching now that did not at the
    previous step is a new event."""

    def __init__(self, width: int):
        self.count = 0
        self._touching = np.zeros((width, width), dtype=bool)

    def update(self, xy_m: np.ndarray, present: np.ndarray, within_m: float) -> None:
        cols = np.nonzero(present)[0]
        now = np.zeros_like(self._touching)
        if len(cols) > 1:
            d = np.linalg.norm(xy_m[cols, None, :] - xy_m[None, cols, :], axis=-1)
            close = d <= within_m
            np.fill_diagonal(close, False)
            now[np.ix_(cols, cols)] = close
        self.count += int(np.triu(now & ~self._touching).sum())
        self._touching = now


def recorded_contacts(scene: Scene, within_m: float) -> int:
    """Contact events between recorded people (centres within ``within_m`` at the same
    annotated frame; a lasting contact counts once per pair)."""
    table = scene.frame_table
    events, before = 0, set()
    for f in range(len(table.frames)):
        ids, xy = table.ids[f], table.xy_m[f]
        keep = ids >= 0
        ids, xy = ids[keep], xy[keep]
        d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
        i, j = np.nonzero(np.triu(d <= within_m, 1))
        now = {(int(min(a, b)), int(max(a, b))) for a, b in zip(ids[i], ids[j], strict=True)}
        events += len(now - before)
        before = now
    return events


def _simulate(
    scene: Scene, config: CrowdConfig, orca: OrcaConfig | None, sim: SimConfig, mode: str
) -> tuple[SimulatedCrowd, np.ndarray, np.ndarray, int]:
    """The whole scene as one crowd; returns the crowd at the end, the positions (T, Q, 2)
    (NaN where absent), the simulator's frames (T,) and the contact events."""
    first, last = int(scene.frames[0]), int(scene.frames[-1])
    step = scene.frame_step
    overtime = int(np.ceil(config.overtime_s / scene.dt_s))
    horizon = (last - first + step - 1) // step
    plan = plan_crowd(scene, np.array([first]), np.array([-1]), horizon, config)
    crowd = new_crowd(mode, scene, plan, config, sim, orca)
    contacts = _ContactEvents(plan.ids.shape[1])
    no_robot = (np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1, dtype=bool))
    history = [np.where(crowd.present[0][:, None], crowd.xy_m[0], np.nan)]
    contacts.update(crowd.xy_m[0], crowd.present[0], config.forces.person_d_m)
    for _ in range(horizon + overtime + 1):
        if (crowd.status == GONE).all():
            break
        crowd.step(*no_robot)
        contacts.update(crowd.xy_m[0], crowd.present[0], config.forces.person_d_m)
        history.append(np.where(crowd.present[0][:, None], crowd.xy_m[0], np.nan))
    frames = first + step * np.arange(len(history))
    return crowd, np.array(history), frames, contacts.count


def _errors(
    scene: Scene, crowd: SimulatedCrowd, history: np.ndarray, frames: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Every person-frame's distance to the recording (pooled) and each person's distance at
    their recorded last frame."""
    return _distances(scene, crowd.plan.ids[0], history, frames)


def _distances(
    scene: Scene, ids: np.ndarray, history: np.ndarray, frames: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_errors` of any ``history`` (T, Q, 2) of people ``ids`` (Q,)."""
    pooled, final = [], []
    for q, pid in enumerate(ids):
        # After leaving, a person counts where they were last (at the goal, for most).
        pair = None if pid < 0 else person_offsets(scene, int(pid), history[:, q], frames)
        if pair is None:
            continue
        d = np.linalg.norm(pair[0] - pair[1], axis=1)
        pooled.append(d)
        final.append(d[-1])
    return np.concatenate(pooled) if pooled else np.zeros(0), np.array(final)


def _group_spacing_error(
    scene: Scene, crowd: SimulatedCrowd, history: np.ndarray, frames: np.ndarray
) -> float:
    """:attr:`Calibration.group_spacing_error_m` of the simulated ``history`` (T, Q, 2)."""
    ids, group = crowd.plan.ids[0], crowd.plan.group[0]
    errors = []
    for g in np.unique(group[(group >= 0) & (ids >= 0)]):
        members = np.flatnonzero((group == g) & (ids >= 0))
        for a, b in itertools.combinations(members.tolist(), 2):
            ta, tb = scene.track(int(ids[a])), scene.track(int(ids[b]))
            lo, hi = max(ta.frames[0], tb.frames[0]), min(ta.frames[-1], tb.frames[-1])
            at = (frames >= lo) & (frames <= hi)
            simulated = np.linalg.norm(history[at, a] - history[at, b], axis=1)
            recorded = np.linalg.norm(
                recorded_at(ta, frames[at]) - recorded_at(tb, frames[at]), axis=1
            )
            both = np.isfinite(simulated)
            errors.append(np.abs(simulated - recorded)[both])
    pooled = np.concatenate(errors) if errors else np.zeros(0)
    return float(pooled.mean()) if len(pooled) else float("nan")


def calibrate(
    scene: Scene,
    config: CrowdConfig | None = None,
    sim: SimConfig | None = None,
    *,
    free: bool = True,
    crowd: str = "reactive",
    orca: OrcaConfig | None = None,
) -> Calibration:
    """The calibration figures of ``scene`` (module doc) for the crowd model ``crowd`` (one of
    :data:`SIMULATED_CROWDS`; ``orca``: ORCA's settings); ``free=False`` skips the reference
    simulation of walkers who ignore each other (``free_error_m`` is then NaN). ``config``:
    the crowd's parameters (default: ``crowd``'s own, :func:`crowd_model_of`)."""
    sim = sim or SimConfig()
    if crowd not in SIMULATED_CROWDS:
        raise DeepMotionError(
            f"calibrate takes a simulated crowd, one of {', '.join(SIMULATED_CROWDS)}; "
            f"got {crowd!r}"
        )
    config = config or crowd_model_of(crowd)
    if len(scene.frames) == 0:
        raise DeepMotionError(f"scene {scene.name!r} has no annotated frames to calibrate on")
    simulated, history, frames, contacts = _simulate(scene, config, orca, sim, crowd)
    pooled, final = _errors(scene, simulated, history, frames)
    free_pooled = np.zeros(0)
    if free:
        free_pooled, _ = _errors(scene, *_simulate(scene, *_ignoring(config, orca), sim, crowd)[:3])
    used = simulated.plan.ids[0] >= 0
    reached = simulated.reached[0][used]
    tracks = [scene.track(int(p)) for p in simulated.plan.ids[0][used]]
    recorded_s = np.array([(t.frames[-1] - t.frames[0]) / scene.frame_step for t in tracks])
    taken_s = (simulated.left_step[0] - simulated.plan.enter_step[0])[used]
    ratio = taken_s[reached] / np.maximum(recorded_s[reached], 1.0)
    n = int(used.sum())
    return Calibration(
        scene=scene.name,
        people=n,
        mean_error_m=float(pooled.mean()) if len(pooled) else float("nan"),
        final_error_m=float(final.mean()) if len(final) else float("nan"),
        reached=float(reached.sum() / max(n, 1)),
        time_ratio=float(ratio.mean()) if len(ratio) else float("nan"),
        contacts_per_person=contacts / max(n, 1),
        recorded_contacts_per_person=recorded_contacts(scene, config.forces.person_d_m) / max(n, 1),
        free_error_m=float(free_pooled.mean()) if len(free_pooled) else float("nan"),
        group_spacing_error_m=_group_spacing_error(scene, simulated, history, frames),
    )


def _ignoring(config: CrowdConfig, orca: OrcaConfig | None) -> tuple[CrowdConfig, OrcaConfig]:
    """The walkers who ignore each other of ``config`` (and ORCA's ``orca``): no people
    forces, no sidestep, no time to collision, no group pull; for ORCA no neighbours."""
    ignoring = with_params(
        config, person_a_mps2=0.0, sidestep_factor=0.0, k_m2=0.0, group_attraction_per_s2=0.0
    )
    return ignoring, dataclasses.replace(orca or OrcaConfig(), max_neighbors=0)


@dataclass(frozen=True)
class BreakdownRow:
    """One kind of walkers of :func:`breakdown`: their mean error (m, as
    :attr:`Calibration.mean_error_m`) and its :class:`ErrorParts`."""

    walkers: str
    error_m: float
    parts: ErrorParts

    def as_dict(self) -> dict:
        return {"walkers": self.walkers, "error_m": self.error_m, **self.parts.as_dict()}


# The walkers :func:`breakdown` compares, in its order.
BREAKDOWN_WALKERS = ("straight line, preferred speed", "straight line, timed", "ignoring", "crowd")


def breakdown(
    scene: Scene,
    config: CrowdConfig | None = None,
    sim: SimConfig | None = None,
    *,
    crowd: str = "reactive",
    orca: OrcaConfig | None = None,
) -> list[BreakdownRow]:
    """Where ``scene``'s calibration error comes from (:mod:`deepmotion.simulator.error_parts`):
    the desired motion alone, not simulated (the straight line to the goal at the preferred
    speed, and timed to arrive at the recorded end), the simulated walkers who ignore each
    other (``free_error_m``'s) and the crowd ``crowd`` itself, a row each
    (:data:`BREAKDOWN_WALKERS`)."""
    sim = sim or SimConfig()
    config = config or crowd_model_of(crowd)
    simulated, history, frames, _ = _simulate(scene, config, orca, sim, crowd)
    ids = simulated.plan.ids[0]
    free, free_history, free_frames = _simulate(scene, *_ignoring(config, orca), sim, crowd)[:3]
    runs = [  # (who, their positions, the frames of those positions)
        (ids, straight_line_history(scene, ids, frames, timed=False), frames),
        (ids, straight_line_history(scene, ids, frames, timed=True), frames),
        (free.plan.ids[0], free_history, free_frames),
        (ids, history, frames),
    ]
    rows = []
    for name, (who, h, at) in zip(BREAKDOWN_WALKERS, runs, strict=True):
        pooled, _ = _distances(scene, who, h, at)
        error = float(pooled.mean()) if len(pooled) else float("nan")
        rows.append(BreakdownRow(name, error, error_parts(scene, who, h, at)))
    return rows


# The parameters :func:`tune` may vary: the social force terms and the crowd's own.
FORCE_PARAMS = ("kappa_per_s", "person_a_mps2", "person_b_m", "anisotropy_lambda")
CROWD_PARAMS = ("sidestep_factor", "group_factor", "group_attraction_per_s2")
# The power-law (time-to-collision) terms, ``CrowdConfig.power_law``; its sidestep is named
# ``power_law_sidestep`` beside the social force's ``sidestep_factor``.
POWER_LAW_PARAMS = (
    "k_m2",
    "tau0_s",
    "sensing_m",
    "max_accel_mps2",
    "power_law_sidestep",
    "head_on_sidestep",
)
# The grid of ``deepmotion crowd tune`` (docs/crowd.md): 180 settings.
TUNING_GRID: dict[str, tuple[float, ...]] = {
    "person_a_mps2": (1.5, 2.66, 4.0, 6.0, 8.0),
    "person_b_m": (0.1, 0.15, 0.2, 0.3, 0.4, 0.6),
    "sidestep_factor": (0.5, 1.0, 2.0),
    "group_factor": (0.3, 1.0),
}
# The grid of ``deepmotion crowd tune --crowd power_law`` (docs/crowd.md): 9 settings of the
# energy and the cap of each pair's push, on top of the tuned power-law crowd (tau0 = 3 s, no
# distance repulsion between people).
POWER_LAW_GRID: dict[str, tuple[float, ...]] = {
    "k_m2": (0.02, 0.1, 0.5),
    "max_accel_mps2": (2.0, 5.0, 20.0),
}
# ORCA's settings (``OrcaConfig``) ``deepmotion crowd tune --crowd orca`` may vary.
ORCA_PARAMS = (
    "neighbor_dist_m",
    "max_neighbors",
    "time_horizon_s",
    "time_horizon_obst_s",
    "margin_m",
    "robot_margin_m",
)
# The grid of ``deepmotion crowd tune --crowd orca`` (docs/crowd.md): 12 settings.
ORCA_GRID: dict[str, tuple[float, ...]] = {
    "time_horizon_s": (0.5, 1.0, 2.0),
    "neighbor_dist_m": (2.0, 5.0),
    "margin_m": (0.0, 0.05),
}


def default_grid(crowd: str, model: str = "social_force") -> dict[str, tuple[float, ...]]:
    """The grid ``tune`` scores for the simulated crowd ``crowd`` with parameters of the
    interaction ``model`` (``CrowdConfig.model``) when none is given: :data:`ORCA_GRID` for
    ORCA, else :data:`POWER_LAW_GRID` or :data:`TUNING_GRID`."""
    if crowd not in SIMULATED_CROWDS:
        raise DeepMotionError(f"tune takes one of {', '.join(SIMULATED_CROWDS)}, got {crowd!r}")
    if crowd == "orca":
        return dict(ORCA_GRID)
    return dict(POWER_LAW_GRID if model == "power_law" else TUNING_GRID)


def with_orca_params(orca: OrcaConfig | None = None, **params: float) -> OrcaConfig:
    """``orca`` (default ``OrcaConfig()``) with some of :data:`ORCA_PARAMS` replaced."""
    unknown = sorted(set(params) - set(ORCA_PARAMS))
    if unknown:
        raise DeepMotionError(
            f"unknown ORCA parameter {', '.join(unknown)}; expected some of "
            f"{', '.join(ORCA_PARAMS)}"
        )
    values = {k: int(v) if k == "max_neighbors" else float(v) for k, v in params.items()}
    if "max_neighbors" in params and values["max_neighbors"] != params["max_neighbors"]:
        raise DeepMotionError(
            f"max_neighbors must be a whole number, got {params['max_neighbors']}"
        )
    return dataclasses.replace(orca or OrcaConfig(), **values)


def settings_of(
    params: Mapping[str, float], base: CrowdConfig, orca: OrcaConfig | None = None
) -> tuple[CrowdConfig, OrcaConfig]:
    """A tuning setting ``params`` (crowd and ORCA parameters mixed, as :class:`Trial` keeps
    them) as the crowd's parameters on top of ``base`` and ORCA's on top of ``orca``."""
    own = {k: v for k, v in params.items() if k in ORCA_PARAMS}
    rest = {k: v for k, v in params.items() if k not in ORCA_PARAMS}
    return with_params(base, **rest), with_orca_params(orca, **own)


def with_params(config: CrowdConfig, **params: float) -> CrowdConfig:
    """``config`` with some of :data:`FORCE_PARAMS`, :data:`CROWD_PARAMS` and
    :data:`POWER_LAW_PARAMS` replaced."""
    known = FORCE_PARAMS + CROWD_PARAMS + POWER_LAW_PARAMS
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise DeepMotionError(
            f"unknown crowd parameter {', '.join(unknown)}; expected some of {', '.join(known)}"
        )
    forces = {k: float(v) for k, v in params.items() if k in FORCE_PARAMS}
    own = {k: float(v) for k, v in params.items() if k in CROWD_PARAMS}
    law = {
        "sidestep_factor" if k == "power_law_sidestep" else k: float(v)
        for k, v in params.items()
        if k in POWER_LAW_PARAMS
    }
    return dataclasses.replace(
        config,
        forces=dataclasses.replace(config.forces, **forces),
        power_law=dataclasses.replace(config.power_law, **law),
        **own,
    )


@dataclass(frozen=True)
class Trial:
    """One setting of :func:`tune`: its parameters, each training scene's calibration, the
    objective (the mean over the scenes of ``mean_error_m``) and whether it is feasible (on
    every scene no more contacts per person than the recording has)."""

    params: dict[str, float]
    scenes: tuple[Calibration, ...]
    objective_m: float
    feasible: bool

    def as_dict(self) -> dict:
        return {
            "params": self.params,
            "objective_m": self.objective_m,
            "feasible": self.feasible,
            "scenes": [c.as_dict() for c in self.scenes],
        }


def tune(
    scenes: Sequence[Scene],
    grid: Mapping[str, Sequence[float]] | None = None,
    base: CrowdConfig | None = None,
    *,
    crowd: str = "reactive",
    orca: OrcaConfig | None = None,
    on_trial: Callable[[Trial], None] | None = None,
) -> list[Trial]:
    """Calibrate every setting of ``grid`` (default :func:`default_grid` of ``crowd``; the
    full product of its values, crowd parameters on top of ``base``, default ``crowd``'s own,
    and ORCA's, :data:`ORCA_PARAMS`, on top of ``orca``) in the simulated crowd ``crowd`` on
    ``scenes`` (training scenes only) and return the trials best first: the feasible ones by
    objective, then the others by their excess of contacts over the recording's."""
    base = base or crowd_model_of(crowd)
    grid = default_grid(crowd, base.model) if grid is None else dict(grid)
    if not scenes:
        raise DeepMotionError("tune needs at least one training scene")
    names = sorted(grid)
    trials = []
    for values in itertools.product(*(grid[k] for k in names)):
        params = {k: float(v) for k, v in zip(names, values, strict=True)}
        config, orca_config = settings_of(params, base, orca)
        figures = tuple(
            calibrate(s, config, free=False, crowd=crowd, orca=orca_config) for s in scenes
        )
        trial = Trial(
            params=params,
            scenes=figures,
            objective_m=float(np.mean([c.mean_error_m for c in figures])),
            feasible=all(c.contacts_per_person <= c.recorded_contacts_per_person for c in figures),
        )
        trials.append(trial)
        if on_trial is not None:
            on_trial(trial)
    return sorted(trials, key=_rank)


def _rank(trial: Trial) -> tuple[int, float]:
    if trial.feasible:
        return (0, trial.objective_m)
    excess = sum(
        max(c.contacts_per_person - c.recorded_contacts_per_person, 0.0) for c in trial.scenes
    )
    return (1, excess)
