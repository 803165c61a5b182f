"""``CrowdReplayEnv``: the replay simulator as a Gymnasium environment, one robot per episode."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from deepmotion.data.scene import Scene, load_scene
from deepmotion.errors import DeepMotionError
from deepmotion.simulator.accounting import END_GOAL, END_TIMEOUT
from deepmotion.simulator.config import CROWD_MODES, SimConfig
from deepmotion.simulator.encoding import N_BINS, STATE_WIDTH, build_state
from deepmotion.simulator.policy import Action, Observation
from deepmotion.simulator.replay import ReplayBatch, starts_at_goal

OBSERVATION_MODES = ("dict", "state")


@dataclass(frozen=True)
class RewardConfig:
    """The optional shaped reward, per step (dimensionless; progress is counted in metres).

    ``progress_weight * (d_{t-1} - d_t)`` with ``d`` the distance to the goal in metres, minus
    ``contact_penalty`` per new contact with a person, minus ``wall_penalty`` per new wall
    contact, plus ``goal_bonus`` on the step that reaches the goal.
    """

    progress_weight: float = 1.0
    contact_penalty: float = 1.0
    wall_penalty: float = 0.5
    goal_bonus: float = 10.0


class CrowdReplayEnv(gym.Env):
    """A robot replaces one recorded pedestrian of a scene; everyone else replays the data
    (or, with ``crowd="reactive"``, ``"power_law"`` or ``"orca"``, is simulated and makes way
    for the robot).

    ## Description

    The replay simulator of DeepMoTIon (Hamandi et al. 2019) for one episode at a time. At
    ``reset`` one person of the scene is chosen and replaced by a holonomic disc robot that
    starts at that person's first annotated position and frame; its goal is the person's last
    position. All other people move as recorded and do not react to the robot. Time advances by
    the dataset's step, ``scene.dt_s`` = 0.4 s (2.5 Hz). The robot carries a 360-beam LiDAR in
    the world frame (beam ``k`` at ``k`` degrees counter-clockwise from +x) that returns the
    distance in metres to the first obstacle pixel or person disc, capped at the range. The
    point of the environment is imitation (compare the robot's path with ``info``'s
    ``human_xy_m``), not reinforcement learning; the reward is a documented convenience.

    ## Observation Space

    With ``observation="dict"`` (default), a ``Dict``:

    | key | shape | dtype | range | unit | meaning |
    |---|---|---|---|---|---|
    | ``scans_m`` | (2, 360) | float32 | [0, lidar_range_m] | m | row 0: previous scan z_{t-1}, row 1: current z_t (at t = 0 both are z_0) |
    | ``target_direction`` | (360,) | float32 | {0, 1} | - | one-hot of the direction robot -> goal, bin = floor(angle in degrees), world frame |
    | ``target_distance_m`` | (1,) | float32 | [0, max_distance_m] | m | distance robot -> goal |

    With ``observation="state"``, the network input of the paper as a ``Box`` (2, 721) float32:
    rows ``[z_{t-1}, tau_t]`` and ``[z_t, tau_t]`` with ``tau_t`` = the 360 one-hot values
    followed by the distance in metres (columns 0-359 in [0, lidar_range_m] m, 360-719 in {0, 1},
    720 in [0, max_distance_m] m). ``to_state(dict_obs)`` converts the first form into the
    second. ``max_distance_m`` bounds the distance: the diagonal of the box holding the map and
    all tracks plus ``max_steps * max_speed_mps * dt_s`` (the farthest the robot can walk).

    ## Action Space

    ``Box(low=[0, 0], high=[360, max_speed_mps], dtype=float32)``: ``[heading_deg, speed_mps]``.
    The heading is in degrees, world frame, counter-clockwise from +x, taken modulo 360; the
    speed in m/s is clipped to [0, max_speed_mps] (2.5 by default). The robot moves
    ``speed * 0.4 s`` along the heading; a move into a static obstacle stops at contact (a wall
    contact).

    ## Rewards

    ``reward=RewardConfig()`` (default): ``progress_weight * (d_{t-1} - d_t)`` (metres of
    progress towards the goal) ``- contact_penalty * new person contacts - wall_penalty * new
    wall contacts + goal_bonus`` on reaching the goal. With ``reward=None`` every reward is 0.

    ## Starting State

    The chosen person's first annotated position, at their first frame, at rest. The person is
    ``options["person_id"]`` if given (an integral id: an int, a numpy integer or a whole float
    such as 3.0; 3.7 or "3" is an error), else drawn uniformly from the usable people (at least two
    annotated positions and a goal farther than ``goal_tolerance_m`` from the start; restricted
    to ``people`` if given) with ``self.np_random``.

    ## Episode End

    * ``terminated``: the robot's centre is within ``goal_tolerance_m`` (0.5 m) of the goal.
    * ``truncated``: ``max_steps`` (400) steps have been taken without reaching the goal.
    Collisions do not end an episode (the paper counts them). Stepping an ended episode raises.

    ``info`` (after ``reset`` and every ``step``): ``person_id``, ``frame`` (dataset frame
    number), ``step``, ``robot_xy_m`` (2,), ``goal_xy_m`` (2,), ``distance_to_goal_m``,
    ``gap_m`` (smallest gap to a present person: centre distance minus both radii, floored at
    0; ``inf`` when nobody is there), ``contacts`` and ``wall_contacts`` (contact events so far;
    a lasting contact counts once), ``human_xy_m`` (the person's recorded track, (M, 2) m).

    ## Arguments

    ```python
    gymnasium.make("deepmotion/CrowdReplay-v0", scene="path/to/seq_eth",
                   config=SimConfig(), crowd=None, people=None, observation="dict",
                   reward=RewardConfig(), render_mode=None, lidar_caster="exact")
    ```

    * ``scene``: a loaded ``Scene`` or the path of a folder in the EWAP layout.
    * ``config``: ``SimConfig`` (LiDAR range, radii, goal tolerance, max steps, max speed).
    * ``crowd``: ``"replay"``, ``"reactive"``, ``"power_law"`` or ``"orca"`` (default:
      ``config.crowd``, ``"replay"``). In a simulated crowd the other people are simulated from
      their recorded starts and goals and avoid the robot: by the social force model
      (``"reactive"``, ``deepmotion.simulator.crowd``), the same with the time-to-collision
      power law (``"power_law"``) or ORCA (``"orca"``, needs the orca extra); the scans,
      contacts and gaps come from them, and ``render`` draws their recorded positions as rings.
    * ``people``: the person ids episodes may replace (e.g. a test split); default all usable.
    * ``observation``: ``"dict"`` or ``"state"`` (see above).
    * ``reward``: a ``RewardConfig`` or ``None``.
    * ``render_mode``: ``None`` or ``"rgb_array"`` (a frame of the map, people, rays and goal).
    * ``lidar_caster``: ``"exact"`` (default) or ``"fast"``: how the LiDAR casts the static map
      (``LidarConfig.caster``; "fast" looks it up in a table built once per map, each beam
      within 5 mm sideways of the exact one; people are always cast exactly).

    ## Version History

    * v0: initial version (deepmotion 0.1.0).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 2.5}

    def __init__(
        self,
        scene: Scene | str | Path,
        *,
        config: SimConfig | None = None,
        crowd: str | None = None,
        people: list[int] | None = None,
        observation: str = "dict",
        reward: RewardConfig | None = RewardConfig(),
        render_mode: str | None = None,
        lidar_caster: str = "exact",
    ):
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        self.config = config or SimConfig()
        # How the LiDAR casts the static map (LidarConfig.caster; checked here, not at reset).
        self.lidar_caster = dataclasses.replace(self.config.lidar, caster=lidar_caster).caster
        if crowd is not None:
            if crowd not in CROWD_MODES:
                raise DeepMotionError(
                    f"crowd must be one of {', '.join(CROWD_MODES)}, got {crowd!r}"
                )
            self.config = dataclasses.replace(self.config, crowd=crowd)
        if self.config.route:
            raise DeepMotionError(
                "CrowdReplayEnv does not route (SimConfig(route=True)): its observation space "
                "bounds the distance to the goal by the scene's size, which a route can exceed; "
                "routing is for evaluate, reproduce and render"
            )
        if observation not in OBSERVATION_MODES:
            raise DeepMotionError(
                f"observation must be one of {OBSERVATION_MODES}, got {observation!r}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise DeepMotionError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.observation_mode = observation
        self.reward_config = reward
        self.render_mode = render_mode
        self._usable_set = set(self.scene.usable_people)
        self.people = self._usable(people)
        self.metadata = dict(self.metadata, render_fps=1.0 / self.scene.dt_s)

        range_m = np.float32(self.config.lidar_range_m)
        self.max_distance_m = self._distance_bound_m()
        n_beams = self.config.n_beams
        if observation == "dict":
            self.observation_space = spaces.Dict(
                {
                    "scans_m": spaces.Box(0.0, range_m, (2, n_beams), np.float32),
                    "target_direction": spaces.Box(0.0, 1.0, (N_BINS,), np.float32),
                    "target_distance_m": spaces.Box(0.0, self.max_distance_m, (1,), np.float32),
                }
            )
        else:
            if n_beams != N_BINS:
                raise DeepMotionError(
                    f"observation='state' needs the paper's {N_BINS} beams, got n_beams={n_beams}"
                )
            high = np.concatenate(
                [np.full(N_BINS, range_m), np.ones(N_BINS), [self.max_distance_m]]
            )
            self.observation_space = spaces.Box(
                np.zeros((2, STATE_WIDTH), np.float32),
                np.tile(high.astype(np.float32), (2, 1)),
                dtype=np.float32,
            )
        self.action_space = spaces.Box(
            np.array([0.0, 0.0], np.float32),
            np.array([360.0, self.config.max_speed_mps], np.float32),
            dtype=np.float32,
        )
        self._batch: ReplayBatch | None = None
        self._last: Observation | None = None
        self._canvas: tuple[int, Any] | None = None  # (person id, its EpisodeCanvas)

    # ------------------------------------------------------------------ people
    def _usable(self, people: list[int] | None) -> list[int]:
        pool = self.scene.people if people is None else [person_id_of(p, "people") for p in people]
        usable = [p for p in pool if self._can_start(p)]
        if not usable:
            raise DeepMotionError(
                f"scene {self.scene.name!r}: no usable person among {len(pool)} (an episode needs "
                f"two annotated positions and a goal farther than {self.config.goal_tolerance_m} m "
                "from the start)"
            )
        return usable

    def _distance_bound_m(self) -> float:
        """An upper bound (m) on the robot-goal distance: the diagonal of the box holding the
        map (if the scene has one) and every track, plus the farthest the robot can walk in
        ``max_steps``."""
        lo, hi = self.scene.world_bounds_m()
        xy = np.concatenate([t.xy_m for t in self.scene.tracks.values()])
        lo, hi = np.minimum(lo, xy.min(axis=0)), np.maximum(hi, xy.max(axis=0))
        walk_m = self.config.max_steps * self.config.max_speed_mps * self.scene.dt_s
        return float(np.ceil(np.linalg.norm(hi - lo) + walk_m))

    def _can_start(self, person_id: int) -> bool:
        """A usable person (``Scene.usable_people``) whose episode is not over at reset."""
        track = self.scene.track(person_id)  # an unknown id is an error naming the ids
        return person_id in self._usable_set and not starts_at_goal(track, self.config)

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        if options.get("person_id") is not None:
            person_id = person_id_of(options["person_id"], "options['person_id']")
            if not self._can_start(person_id):
                raise DeepMotionError(
                    f"scene {self.scene.name!r}: person {person_id} cannot start an episode "
                    f"(fewer than two positions, or the goal within "
                    f"{self.config.goal_tolerance_m} m of the start)"
                )
        else:
            person_id = int(self.people[int(self.np_random.integers(len(self.people)))])
        self._batch = ReplayBatch(
            self.scene, [person_id], self.config, lidar_caster=self.lidar_caster
        )
        self._last = self._batch.observation()
        self._contacts = (0, 0)
        self._distance_m = self._distance_to_goal()
        self._path_xy_m = [self._last.robot_xy_m[0].copy()]
        return self._observation(), self._info()

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._batch is None or self._batch.done:
            raise DeepMotionError("the episode has ended (or never started); call reset() first")
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        if action.shape != (2,):
            raise DeepMotionError(
                f"an action is [heading_deg, speed_mps], shape (2,); got shape {action.shape}"
            )
        if not np.isfinite(action).all():  # -inf too, which clipping would make a stop
            raise DeepMotionError(
                f"an action is two finite numbers [heading_deg, speed_mps]; got {action.tolist()}"
            )
        self._last = self._batch.step(
            Action(np.mod(action[:1], 360.0), np.clip(action[1:], 0.0, None))
        )
        self._path_xy_m.append(self._last.robot_xy_m[0].copy())
        end = self._batch.end[0]
        terminated = bool(end == END_GOAL)
        truncated = bool(end == END_TIMEOUT)
        distance_m = self._distance_to_goal()
        contacts = (int(self._batch.contacts[0]), int(self._batch.wall_contacts[0]))
        reward = shaped_reward(
            self.reward_config,
            (self._distance_m, distance_m),
            (self._contacts[0], contacts[0]),
            (self._contacts[1], contacts[1]),
            terminated,
        )
        self._distance_m, self._contacts = distance_m, contacts
        return self._observation(), float(reward), terminated, truncated, self._info()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self._batch is None:
            return None
        from deepmotion.report.render import EpisodeCanvas, snapshot

        person_id = int(self._batch.person_ids[0])
        if self._canvas is None or self._canvas[0] != person_id:
            track = self.scene.track(person_id)
            canvas = EpisodeCanvas(
                self.scene,
                goal_xy_m=track.goal_xy_m,
                human_xy_m=track.xy_m,
                config=self.config,
                title=f"{self.scene.name} person {person_id}",
            )
            self._canvas = (person_id, canvas)
        recorded = int(self._batch.frames()[0]) if self.config.simulated_crowd else None
        frame = snapshot(
            self.last_observation, self.path_xy_m, self.config.n_beams, recorded_frame=recorded
        )
        return self._canvas[1].draw(frame)

    # ------------------------------------------------------------------ helpers
    @property
    def batch(self) -> ReplayBatch:
        """The underlying one-episode ``ReplayBatch`` (after ``reset``)."""
        if self._batch is None:
            raise DeepMotionError("call reset() first")
        return self._batch

    @property
    def last_observation(self) -> Observation:
        """The simulator's full (privileged) observation of the current step, batch of 1."""
        if self._last is None:
            raise DeepMotionError("call reset() first")
        return self._last

    @property
    def path_xy_m(self) -> np.ndarray:
        """The robot's path so far, (steps + 1, 2) metres, start included."""
        return np.array(self._path_xy_m)

    def _distance_to_goal(self) -> float:
        return float(distances_m(self._last.robot_xy_m[:1], self._last.goal_xy_m[:1])[0])

    def _observation(self) -> Any:
        return observations(
            self._last.state[0], self.observation_mode, self.observation_space, self.config
        )

    def _info(self) -> dict[str, Any]:
        obs, batch = self._last, self._batch
        return {
            "person_id": int(batch.person_ids[0]),
            "frame": int(batch.frames()[0]),
            "step": int(batch.steps[0]),
            "robot_xy_m": obs.robot_xy_m[0].copy(),
            "goal_xy_m": obs.goal_xy_m[0].copy(),
            "distance_to_goal_m": self._distance_to_goal(),
            "gap_m": float(batch.nearest_gap_m[0]),
            "contacts": int(batch.contacts[0]),
            "wall_contacts": int(batch.wall_contacts[0]),
            "human_xy_m": self.scene.track(int(batch.person_ids[0])).xy_m.copy(),
        }


def person_id_of(value: Any, what: str) -> int:
    """``value`` as a person id: an int, a numpy integer or a whole float (3.0); anything else
    (3.7, "3", True, NaN) is a DeepMotionError naming ``what``."""
    integral = isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)
    whole = isinstance(value, float | np.floating) and math.isfinite(value) and value == int(value)
    if not (integral or whole):
        raise DeepMotionError(
            f"{what} must be an integral person id (an int, a numpy integer or a whole float "
            f"such as 3.0), got {value!r}"
        )
    return int(value)


def to_state(observation: dict[str, np.ndarray]) -> np.ndarray:
    """The (2, 721) float32 network state from a ``"dict"`` observation (see the class doc)."""
    target = np.concatenate([observation["target_direction"], observation["target_distance_m"]])
    scans = observation["scans_m"]
    return build_state(scans[0], scans[1], target)


def distances_m(robot_xy_m: np.ndarray, goal_xy_m: np.ndarray) -> np.ndarray:
    """(N,) robot-goal distances in metres from (N, 2) positions (one formula for the single
    and the vector environment, so that both give the same bits)."""
    offset = goal_xy_m - robot_xy_m
    return np.sqrt(offset[:, 0] * offset[:, 0] + offset[:, 1] * offset[:, 1])


def observations(state: np.ndarray, mode: str, space: spaces.Space, config: SimConfig) -> Any:
    """The observation(s) of ``mode`` from network states (..., 2, 721): one episode's
    (2, 721) or a batch's (N, 2, 721), the batch along the first axis of every array."""
    if mode == "state":
        return np.clip(state, space.low, space.high)
    n_beams = config.n_beams
    return {
        "scans_m": np.clip(state[..., :n_beams], 0.0, config.lidar_range_m).astype(np.float32),
        "target_direction": state[..., 1, n_beams : n_beams + N_BINS].copy(),
        "target_distance_m": state[..., 1, n_beams + N_BINS :].copy(),
    }


def shaped_reward(
    reward: RewardConfig | None,
    distance_m: tuple[Any, Any],
    contacts: tuple[Any, Any],
    wall_contacts: tuple[Any, Any],
    terminated: Any,
) -> Any:
    """``RewardConfig``'s reward of a step from (before, after) pairs of the distance to the
    goal (m) and the contact counts; scalars (one episode) or (N,) arrays (a batch)."""
    if reward is None:
        return np.zeros_like(np.asarray(distance_m[1], dtype=np.float64))
    return (
        reward.progress_weight * (distance_m[0] - distance_m[1])
        - reward.contact_penalty * (contacts[1] - contacts[0])
        - reward.wall_penalty * (wall_contacts[1] - wall_contacts[0])
        + np.where(terminated, reward.goal_bonus, 0.0)
    )
