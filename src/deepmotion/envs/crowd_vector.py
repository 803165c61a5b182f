"""``CrowdReplayVectorEnv``: N episodes of the replay simulator as one Gymnasium vector env.

The same episodes, observations, rewards, ends and infos as N :class:`CrowdReplayEnv` in
Gymnasium's ``SyncVectorEnv`` (seeded ``s, s + 1, ...``, autoreset ``NEXT_STEP``), stepped
together. Replayed crowd: one :class:`~deepmotion.simulator.replay.ReplayBatch` of N rows, a
slot whose episode ended restarted alone (``ReplayBatch.restart_rows``). Reactive crowd (whose
per-episode crowds cannot be restarted row by row): the slots that started their episodes at
the same step share one batch (a *cohort*); a restarted slot joins the cohort of its restart
step and a cohort is dropped when none of its slots is left in it, so one ``step`` is a few
batched simulator steps, not N. docs/using.md has the story and the figures.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from deepmotion.data.scene import Scene
from deepmotion.envs.crowd_replay import (
    CrowdReplayEnv,
    RewardConfig,
    distances_m,
    observations,
    person_id_of,
    shaped_reward,
)
from deepmotion.errors import DeepMotionError
from deepmotion.simulator.accounting import END_GOAL, END_TIMEOUT
from deepmotion.simulator.config import SimConfig
from deepmotion.simulator.encoding import N_BINS
from deepmotion.simulator.policy import Action
from deepmotion.simulator.replay import ReplayBatch

# The single env's default reward.
DEFAULT_REWARD = RewardConfig()


@dataclass
class _Cohort:
    """Episodes started at the same step: one batch, and the vector slot of each of its rows
    (-1: that slot has moved on to a newer episode)."""

    batch: ReplayBatch
    slots: np.ndarray  # (k,) int64


class CrowdReplayVectorEnv(VectorEnv):
    """``num_envs`` episodes of :class:`CrowdReplayEnv` stepped together.

    ``gymnasium.make_vec("deepmotion/CrowdReplay-v0", num_envs=N, scene=...)`` builds one
    (``vectorization_mode="vector_entry_point"``, the default for this id); the keyword
    arguments are the single environment's (``render_mode`` must be None: no rendering).

    * Spaces: ``single_observation_space`` and ``single_action_space`` are the single
      environment's; ``observation_space``/``action_space`` stack them (first axis N).
    * ``reset(seed=s)`` seeds slot ``i`` with ``s + i`` (a list: one seed per slot; None: the
      slots keep their generators, fresh ones at first), as ``SyncVectorEnv`` seeds its envs;
      ``options`` are every slot's (``person_id``), plus ``reset_mask`` (N,) bool: reset only
      those slots.
    * Autoreset ``NEXT_STEP`` (``metadata["autoreset_mode"]``, Gymnasium 1.x's default): the
      step after slot ``i`` terminated or truncated ignores its action and returns its new
      episode's first observation and info, reward 0, not terminated, not truncated. The new
      person is drawn by the slot's own generator (seeded once, at ``reset``).
    * ``info``: the single env's keys, each an (N, ...) array with its ``_key`` mask (all
      True); ``human_xy_m`` is an (N,) object array of (M, 2) tracks (their lengths differ).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int,
        scene: Scene | str | Path,
        *,
        config: SimConfig | None = None,
        crowd: str | None = None,
        people: list[int] | None = None,
        observation: str = "dict",
        reward: RewardConfig | None = DEFAULT_REWARD,
        render_mode: str | None = None,
        lidar_caster: str = "exact",
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise DeepMotionError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise DeepMotionError(
                f"the vector environment does not render (render_mode=None), got {render_mode!r}; "
                "render one episode with CrowdReplayEnv(render_mode='rgb_array')"
            )
        # The single env checks the arguments and holds the spaces, the people and the config.
        self.single_env = CrowdReplayEnv(
            scene,
            config=config,
            crowd=crowd,
            people=people,
            observation=observation,
            reward=reward,
            lidar_caster=lidar_caster,
        )
        self.num_envs = int(num_envs)
        self.scene, self.config = self.single_env.scene, self.single_env.config
        self.render_mode = None
        self.single_observation_space = self.single_env.observation_space
        self.single_action_space = self.single_env.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = dict(self.metadata, render_fps=1.0 / self.scene.dt_s)
        n, width = self.num_envs, self.config.n_beams + N_BINS + 1
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._cohorts: list[_Cohort] = []
        self._where = np.full((n, 2), -1, dtype=np.int64)  # (cohort index, row) of each slot
        self._autoreset = np.zeros(n, dtype=bool)
        self._started = np.zeros(n, dtype=bool)
        # The latest state of every slot, copied out of its cohort after each step.
        self._state = np.zeros((n, 2, width), np.float32)
        self._robot_xy_m = np.zeros((n, 2))
        self._goal_xy_m = np.zeros((n, 2))
        self._person_id = np.zeros(n, dtype=np.int64)
        self._frame = np.zeros(n, dtype=np.int64)
        self._step = np.zeros(n, dtype=np.int64)
        self._gap_m = np.zeros(n)
        self._contacts = np.zeros(n, dtype=np.int64)
        self._wall_contacts = np.zeros(n, dtype=np.int64)
        self._end = np.zeros(n, dtype=object)
        self._distance_m = np.zeros(n)

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        n = self.num_envs
        seeds = self._seeds(seed)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        mask = np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if mask.shape != (n,) or not mask.any():
            raise DeepMotionError(
                f"options['reset_mask'] must be an ({n},) bool array with a True, got {mask!r}"
            )
        if not (mask | self._started).all():
            raise DeepMotionError("the first reset() must reset every slot (no reset_mask)")
        for i in np.nonzero(mask)[0]:
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
        self._start(np.nonzero(mask)[0], options)
        self._autoreset[mask] = False
        self._started[mask] = True
        return self._observations(), self._infos()

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started.all():
            raise DeepMotionError("call reset() before step()")
        n = self.num_envs
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != (n, 2):
            raise DeepMotionError(
                f"actions are [heading_deg, speed_mps] per slot, shape ({n}, 2); got {actions.shape}"
            )
        resetting = self._autoreset.copy()
        if not np.isfinite(actions[~resetting]).all():
            bad = np.nonzero(~np.isfinite(actions).all(axis=1) & ~resetting)[0]
            raise DeepMotionError(
                f"an action is two finite numbers [heading_deg, speed_mps]; slots {bad.tolist()} "
                "are not"
            )
        before = self._distance_m.copy(), self._contacts.copy(), self._wall_contacts.copy()
        self._advance(np.nonzero(~resetting)[0], actions)
        terminated = ~resetting & (self._end == END_GOAL)
        truncated = ~resetting & (self._end == END_TIMEOUT)
        rewards = shaped_reward(
            self.single_env.reward_config,
            (before[0], self._distance_m),
            (before[1], self._contacts),
            (before[2], self._wall_contacts),
            terminated,
        ).astype(np.float64)
        if resetting.any():
            self._start(np.nonzero(resetting)[0], {})
        rewards[resetting] = 0.0
        self._autoreset = terminated | truncated
        return self._observations(), rewards, terminated, truncated, self._infos()

    def close_extras(self, **kwargs: Any) -> None:
        self._cohorts = []

    # ------------------------------------------------------------------ slots
    def _seeds(self, seed: int | list[int | None] | None) -> list[int | None]:
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(n)]
        seeds = list(seed)
        if len(seeds) != n:
            raise DeepMotionError(
                f"reset(seed=[...]) needs one seed per slot ({n}), got {len(seeds)}"
            )
        return seeds

    def _start(self, slots: np.ndarray, options: dict[str, Any]) -> None:
        """New episodes in ``slots``, drawn by each slot's generator, as one new cohort."""
        env = self.single_env
        if options.get("person_id") is not None:
            person_id = person_id_of(options["person_id"], "options['person_id']")
            if not env._can_start(person_id):
                raise DeepMotionError(
                    f"scene {self.scene.name!r}: person {person_id} cannot start an episode "
                    f"(fewer than two positions, or the goal within "
                    f"{self.config.goal_tolerance_m} m of the start)"
                )
            ids = [person_id] * len(slots)
        else:
            ids = [int(env.people[int(self._rngs[i].integers(len(env.people)))]) for i in slots]
        if self.config.crowd == "replay" and self._cohorts:
            # One batch of all N slots, restarted row by row (ReplayBatch.restart_rows).
            cohort = self._cohorts[0]
            rows = self._where[slots, 1]
            cohort.batch.restart_rows(rows, ids)
            self._copy_out(cohort, rows, cohort.batch.observation())
            return
        self._leave(slots)
        batch = ReplayBatch(self.scene, ids, self.config, lidar_caster=self.single_env.lidar_caster)
        self._cohorts.append(_Cohort(batch, slots.copy()))
        self._where[slots] = np.stack(
            [np.full(len(slots), len(self._cohorts) - 1), np.arange(len(slots))], 1
        )
        self._copy_out(self._cohorts[-1], np.arange(len(slots)), batch.observation())
        self._drop_empty()

    def _leave(self, slots: np.ndarray) -> None:
        for c, row in self._where[slots]:
            if c >= 0:
                self._cohorts[c].slots[row] = -1

    def _drop_empty(self) -> None:
        keep = [c for c in self._cohorts if (c.slots >= 0).any()]
        if len(keep) < len(self._cohorts):
            self._cohorts = keep
            for index, cohort in enumerate(keep):
                rows = np.nonzero(cohort.slots >= 0)[0]
                self._where[cohort.slots[rows], 0] = index

    def _advance(self, slots: np.ndarray, actions: np.ndarray) -> None:
        """One simulator step of every cohort with a running episode among ``slots``."""
        moving = np.zeros(self.num_envs, dtype=bool)
        moving[slots] = True
        for cohort in self._cohorts:
            rows = np.nonzero((cohort.slots >= 0) & cohort.batch.active)[0]
            rows = rows[moving[cohort.slots[rows]]]
            if len(rows) == 0:
                continue
            heading = np.zeros(cohort.batch.n)
            speed = np.zeros(cohort.batch.n)
            act = actions[cohort.slots[rows]]
            heading[rows] = np.mod(act[:, 0], 360.0)
            speed[rows] = np.clip(act[:, 1], 0.0, None)
            self._copy_out(cohort, rows, cohort.batch.step(Action(heading, speed)))

    def _copy_out(self, cohort: _Cohort, rows: np.ndarray, obs: Any) -> None:
        batch, slots = cohort.batch, cohort.slots[rows]
        self._state[slots] = obs.state[rows]
        self._robot_xy_m[slots] = obs.robot_xy_m[rows]
        self._goal_xy_m[slots] = obs.goal_xy_m[rows]
        self._person_id[slots] = batch.person_ids[rows]
        self._frame[slots] = batch.frames()[rows]
        self._step[slots] = batch.steps[rows]
        self._gap_m[slots] = batch.nearest_gap_m[rows]
        self._contacts[slots] = batch.contacts[rows]
        self._wall_contacts[slots] = batch.wall_contacts[rows]
        self._end[slots] = batch.end[rows]
        self._distance_m[slots] = distances_m(obs.robot_xy_m[rows], obs.goal_xy_m[rows])

    # ------------------------------------------------------------------ outputs
    def _observations(self) -> Any:
        env = self.single_env
        return observations(self._state, env.observation_mode, env.observation_space, self.config)

    def _infos(self) -> dict[str, Any]:
        n = self.num_envs
        tracks = np.empty(n, dtype=object)
        for i, person_id in enumerate(self._person_id):
            tracks[i] = self.scene.track(int(person_id)).xy_m.copy()
        infos = {
            "person_id": self._person_id.copy(),
            "frame": self._frame.copy(),
            "step": self._step.copy(),
            "robot_xy_m": self._robot_xy_m.copy(),
            "goal_xy_m": self._goal_xy_m.copy(),
            "distance_to_goal_m": self._distance_m.copy(),
            "gap_m": self._gap_m.copy(),
            "contacts": self._contacts.copy(),
            "wall_contacts": self._wall_contacts.copy(),
            "human_xy_m": tracks,
        }
        return infos | {f"_{key}": np.ones(n, dtype=bool) for key in list(infos)}

    @property
    def cohorts(self) -> int:
        """How many simulator batches one ``step`` advances at most (replay: 1)."""
        return len(self._cohorts)
