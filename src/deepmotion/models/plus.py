"""``deepmotion_plus``: our own learned planner. It sees people, anticipates them, and keeps
clear of them while walking the way people walk.

What it sees is what the paper's networks see (the 2 x 721 state: scans in raw metres and the
target), plus what it keeps itself as its recurrent state (explicit, so ONNX and the policies
carry it like an LSTM state): the scans of its last ``history - 1`` steps and the velocities it
commanded after each (its own odometry).

Per step:

1. **Goal frame.** Every scan is rotated so that beam 0 points at the goal: beam ``b`` of the
   input is world beam ``b + g`` (``g`` the target's direction bin). For whole-degree rotations
   this is exact, so a rotated scene gives the same input and a rotated action: the network
   never has to learn the 360 orientations of one situation.
2. **Encoder.** The ranges are clipped to ``view_range_m`` (6 m: beyond it a return reads as
   nothing in view; the far walls tell which scene the robot is in, which the network learned
   by heart and misread elsewhere, not how to walk past the people near it). The ``history``
   scans are min-pooled by ``beam_pool`` (the nearest return of
   each group of beams; a pooled beam points at the group's centre) and encoded twice, as
   ``1 / (1 + d / near_scale_m)`` (what is near is large; a 6 m LiDAR's empty beams differ
   little from a 30 m LiDAR's) and as ``min(d, linear_range_m) / linear_range_m`` (fine
   ranges nearby). The robot's last ``history - 1`` velocities enter as two channels each,
   their components along and across every beam (so the scans' apparent motion can be told
   from the people's own). A trunk of circular, dilated convolutions over beams (beam 359 is
   next to beam 0), stride 1, keeps features per beam.
3. **Heads.** *Perception*, per pooled beam: the logit that its nearest return is a person, and
   that person's velocity (m/s, along and across the beam). It is trained on the recording
   (which beam hits whom, and how they move next), which the robot never sees at run time: it
   has to recognise and track people from its scans. Being convolutional it is equivariant to
   rotations, as the physics is. *Direction* and *speed*, from strided convolutions on the
   trunk, flattened, and fully connected layers with the goal distance: 360 logits of the
   heading relative to the goal bearing (bin ``r`` covers ``[r, r + 1)`` degrees
   counter-clockwise from it) and m/s.
4. **Clearance** (no parameters). Every beam the perception head calls a person is a person
   (centre one radius behind the return) walking on at its estimated velocity, every other
   return a static point; for each pooled beam direction and each of ``speed_levels_mps``, the
   smallest gap between them and the robot walking that way at that speed over the next
   ``horizon_steps`` steps, clipped to ``[0, max_clearance_m]`` (static points are kept at a
   smaller margin, ``wall_margin_m``: people's recorded centres come within a body radius of
   walls).
5. **Decision** (eval mode). ``score(r) = log p(r) - safety_weight * max(0, safety_margin_m -
   c(r, v)) / 0.1 m``, ``c(r, v)`` the clearance of heading ``r`` at the predicted speed ``v``
   (interpolated between levels); the heading is the best score. With ``slow_down`` the speed
   also drops to the fastest lower level that keeps the margin when even the best heading is
   short of it.

``forward(state, hidden)`` returns world-frame decision scores ``(B, 360)`` (argmax + 0.5
degrees is the heading, as for every network), the speed ``(B,)`` in m/s and the new state.
Training uses :meth:`PlusNet.heads` on goal-frame inputs directly.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import ClassVar

import torch
from torch import nn

from deepmotion.errors import DeepMotionError
from deepmotion.models.base import StateNetwork
from deepmotion.simulator.encoding import N_BINS

SCAN_COLUMNS = slice(0, N_BINS)
TARGET_COLUMNS = slice(N_BINS, 2 * N_BINS)
DISTANCE_COLUMN = 2 * N_BINS
DEG = torch.pi / 180.0  # radians per degree (torch.deg2rad does not export to ONNX)
SCORE_PER_M = 10.0  # the safety penalty is counted per 0.1 m of missing clearance
N_PACE_FEATURES = 2  # the crowd's pace (m/s / 2) and how many it is seen in (log1p of people)
# The settings that act only when deciding (no weight depends on them): a trained checkpoint can
# be evaluated with other values (``decision`` of ``load_policy``), e.g. chosen on validation.
# (``known_map``, on at training, also makes the training states: see its field.)
DECISION_SETTINGS = (
    "person_threshold",
    "safety_margin_m",
    "safety_weight",
    "slow_down",
    "follow_pace",
    "walking_mps",
    "known_map",
    "goal_cone_deg",
)


@dataclass(frozen=True)
class PlusConfig:
    """Sizes and decision settings of ``deepmotion_plus``. Lengths in metres, speeds in m/s."""

    recurrent: ClassVar[bool] = True  # it carries its scan history across steps (not a field)
    # the settings a trained checkpoint may be driven with changed (not a field)
    decision_settings: ClassVar[tuple[str, ...]] = DECISION_SETTINGS
    history: int = 4  # scans in the input: the current one and history - 1 before it
    beam_pool: int = 4  # min-pool the 360 beams by this factor before the convolutions
    trunk_channels: int = 64
    trunk_dilations: tuple[int, ...] = (1, 2, 4, 8, 1)  # circular conv layers, stride 1
    head_channels: tuple[int, ...] = (32, 32, 32)  # direction branch: stride-2 conv layers
    kernel_size: int = 5
    hidden_size: int = 128
    # the ranges the network reads are clipped here (None: the LiDAR's own range): what lies
    # farther tells which scene the robot is in, not how to walk past the people near it
    view_range_m: float | None = 6.0
    near_scale_m: float = 1.0  # range encoding 1 / (1 + d / near_scale_m)
    linear_range_m: float = 10.0  # range encoding min(d, linear_range_m) / linear_range_m
    speed_levels_mps: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5, 2.0)
    step_s: float = 0.4  # the simulator's step, for the clearance's prediction
    horizon_steps: int = 3
    person_radius_m: float = 0.2
    contact_m: float = 0.4  # centre distance of a contact (robot radius + person radius)
    wall_contact_m: float = 0.2  # distance from the robot's centre to a static return (radius)
    wall_margin_m: float = 0.05  # the clearance kept from static returns
    person_threshold: float = 0.5  # perception probability above which a beam is a person
    max_clearance_m: float = 1.5
    safety_margin_m: float = 0.3
    safety_weight: float = 3.0  # score penalty per 0.1 m of clearance below the margin
    # The crowd's pace as an input of the direction and speed layers: the mean speed of the
    # people the perception head sees within view (weighted by how sure it is) and how many
    # they are, so that the speed can follow the people around (and, alone, the pace learned
    # from people alone). Off in checkpoints written before it existed.
    pace_features: bool = False
    # Decision (no parameters): walk no faster than the people walking within view (their
    # mean speed as the perception head estimates it, people below ``walking_mps`` left out);
    # alone, or among people who stand, at the predicted speed.
    follow_pace: bool = False
    walking_mps: float = 0.3
    slow_down: bool = False  # drop to a safer speed level when the best heading is short
    # Decision (acted on by the policy, not the network): the robot knows the static map, and
    # the network reads its scans with the map's returns taken out (models.known_map). On at
    # training, the training states are cast so too (training.plus_data.LabelConfig): the
    # network then never sees a wall; a checkpoint trained either way can be driven either way.
    known_map: bool = False
    # Decision: never head more than this many degrees away from the goal's bearing (None: any
    # heading); 90 never walks away from the goal, the walk-offs of unseen places.
    goal_cone_deg: float | None = None
    max_speed_mps: float = 2.5

    def __post_init__(self) -> None:
        for name in ("trunk_dilations", "head_channels"):
            object.__setattr__(self, name, tuple(int(c) for c in getattr(self, name)))
        object.__setattr__(self, "speed_levels_mps", tuple(float(v) for v in self.speed_levels_mps))
        levels = self.speed_levels_mps
        problems = []
        if self.history < 1:
            problems.append("history >= 1")
        if self.beam_pool < 1 or N_BINS % self.beam_pool:
            problems.append(f"beam_pool dividing {N_BINS}")
        if self.trunk_channels < 1 or not self.trunk_dilations or min(self.trunk_dilations) < 1:
            problems.append("trunk_channels >= 1 and positive trunk_dilations")
        if not self.head_channels or min(self.head_channels) < 1:
            problems.append("positive head_channels")
        if self.kernel_size < 1 or self.kernel_size % 2 == 0:
            problems.append("an odd kernel_size")
        if self.view_range_m is not None and not self.view_range_m > 0:
            problems.append("view_range_m > 0 (or None)")
        if self.hidden_size < 1 or self.near_scale_m <= 0 or self.linear_range_m <= 0:
            problems.append("hidden_size >= 1, near_scale_m > 0 and linear_range_m > 0")
        if len(levels) < 2 or list(levels) != sorted(set(levels)) or levels[0] != 0.0:
            problems.append("speed_levels_mps increasing from 0.0, at least two")
        if self.step_s <= 0 or self.horizon_steps < 1:
            problems.append("step_s > 0 and horizon_steps >= 1")
        if self.person_radius_m < 0 or self.contact_m < 0 or not 0 < self.person_threshold < 1:
            problems.append("radii >= 0 and person_threshold in (0, 1)")
        if self.wall_contact_m < 0 or not 0.0 <= self.wall_margin_m <= self.safety_margin_m:
            problems.append("wall_contact_m >= 0 and 0 <= wall_margin_m <= safety_margin_m")
        if self.safety_weight < 0 or not 0.0 <= self.safety_margin_m < self.max_clearance_m:
            problems.append("safety_weight >= 0 and 0 <= safety_margin_m < max_clearance_m")
        if not self.walking_mps >= 0:
            problems.append("walking_mps >= 0")
        if self.goal_cone_deg is not None and not 0 < self.goal_cone_deg <= 180:
            problems.append("goal_cone_deg in (0, 180] (or None)")
        if problems:
            raise DeepMotionError(f"PlusConfig needs {', '.join(problems)}; got {self}")

    @property
    def n_levels(self) -> int:
        return len(self.speed_levels_mps)

    @property
    def n_beams(self) -> int:
        """Pooled beams: the perception head's outputs and the clearance's heading bins."""
        return N_BINS // self.beam_pool

    def beam_centres_deg(self) -> torch.Tensor:
        """Directions (degrees, goal frame) of the pooled beams: the centre of each group."""
        return torch.arange(self.n_beams) * self.beam_pool + (self.beam_pool - 1) / 2


def within_view(scans_m: torch.Tensor, view_range_m: float | None) -> torch.Tensor:
    """Ranges clipped to ``view_range_m`` (unchanged when it is None): a return farther away
    reads as "nothing within view"."""
    if view_range_m is None:
        return scans_m
    return torch.clamp(scans_m, max=view_range_m)


def circular_pad(x: torch.Tensor, pad: int) -> torch.Tensor:
    """Pad the last axis of ``x`` circularly by ``pad`` on each side (beam 359 next to 0)."""
    if pad == 0:
        return x
    return torch.cat([x[..., -pad:], x, x[..., :pad]], dim=-1)


def min_pool(scans_m: torch.Tensor, pool: int) -> torch.Tensor:
    """The nearest return of each group of ``pool`` beams: (..., 360) -> (..., 360 / pool)."""
    if pool == 1:
        return scans_m
    return scans_m.unflatten(-1, (-1, pool)).amin(dim=-1)


def _components(vectors: torch.Tensor, units: torch.Tensor) -> torch.Tensor:
    """Components (B, K, N) of vectors (B, K, 2) along unit vectors (N, 2): the one batched
    matrix product ``torch.einsum("bkc,nc->bkn", vectors, units)`` computes, without parsing
    the equation at every call (the same operands, so the same kernel and the same bits)."""
    products = torch.bmm(vectors.reshape(1, -1, 2), units.t()[None])  # (1, B K, N)
    return products.view(*vectors.shape[:-1], units.shape[0])


def _rotate(vectors: torch.Tensor, angle_deg: torch.Tensor) -> torch.Tensor:
    """Vectors (B, K, 2) rotated counter-clockwise by ``angle_deg`` (B,) degrees."""
    rad = (angle_deg.to(vectors.dtype) * DEG).unsqueeze(1)
    c, s = torch.cos(rad), torch.sin(rad)
    x, y = vectors[..., 0], vectors[..., 1]
    return torch.stack([c * x - s * y, s * x + c * y], dim=-1)


def _in_view(pooled_m: torch.Tensor, config: PlusConfig) -> torch.Tensor:
    """Which pooled beams (B, n_beams) have a return within the view (a beam clipped to the
    view reads "nothing in view"; every beam without a view limit)."""
    return pooled_m < (config.view_range_m or float("inf")) - 1e-3


def _speeds(velocity_mps: torch.Tensor) -> torch.Tensor:
    """Speeds (...) of velocities (..., 2) in m/s (a square root safe at 0)."""
    return torch.sqrt((velocity_mps * velocity_mps).sum(-1) + 1e-12)


def crowd_pace(seen: torch.Tensor, pooled_m: torch.Tensor, config: PlusConfig) -> torch.Tensor:
    """The pace features (B, 2) from the perception outputs ``seen`` (B, 3, n_beams: person
    logit, velocity along and across each pooled beam) and the current pooled ranges (B,
    n_beams): the people's mean speed (m/s, halved), each beam weighted by its person
    probability (beams beyond the view, or without a return, count 0), and log1p of the
    number of people seen (the weights' sum over the beams a disc spans, about two). Alone,
    both are about 0. Computed on the perception outputs detached: the speed's loss does not
    train the perception head."""
    weight = torch.sigmoid(seen[:, 0]) * _in_view(pooled_m, config).to(seen.dtype)
    speed = _speeds(seen[:, 1:].transpose(1, 2))  # (B, n_beams)
    total = weight.sum(dim=1, keepdim=True)
    pace = (weight * speed).sum(dim=1, keepdim=True) / (total + 1e-3)
    return torch.cat([pace / 2.0, torch.log1p(total / 2.0)], dim=1)


def walkers_pace(
    speed_mps: torch.Tensor,
    person_prob: torch.Tensor,
    person_velocity_mps: torch.Tensor,
    pooled_m: torch.Tensor,
    config: PlusConfig,
) -> torch.Tensor:
    """The speed (B,) capped at the pace of the people walking within view: the mean of the
    estimated speeds of the beams seen as people (probability above ``person_threshold``,
    nearer than the view) whose speed is at least ``walking_mps``; unchanged where nobody walks
    within view."""
    seen = (person_prob > config.person_threshold) & _in_view(pooled_m, config)
    people_speed = _speeds(person_velocity_mps)
    walking = (seen & (people_speed >= config.walking_mps)).to(speed_mps.dtype)
    count = walking.sum(dim=1)
    pace = (walking * people_speed).sum(dim=1) / torch.clamp(count, min=1.0)
    return torch.where(count > 0, torch.minimum(speed_mps, pace), speed_mps)


class PlusNet(StateNetwork):
    """The ``deepmotion_plus`` network; see the module docstring."""

    recurrent = True

    def __init__(self, config: PlusConfig | None = None):
        super().__init__()
        self.config = config = config or PlusConfig()
        k, ch = config.kernel_size, config.trunk_channels
        n_inputs = 2 * config.history + 2 * (config.history - 1)  # two encodings, velocities
        self.trunk = nn.ModuleList(
            nn.Conv1d(n_inputs if i == 0 else ch, ch, k, dilation=d)
            for i, d in enumerate(config.trunk_dilations)
        )
        self.perception = nn.Conv1d(ch, 3, 1)  # person logit, velocity along, across
        branch = []
        width, in_ch = config.n_beams, ch
        for out_ch in config.head_channels:
            branch.append(nn.Conv1d(in_ch, out_ch, k, stride=2))
            width = (width + 1) // 2
            in_ch = out_ch
        self.branch = nn.ModuleList(branch)
        n_goal = 3 + (N_PACE_FEATURES if config.pace_features else 0)
        self.fc = nn.Sequential(
            nn.Linear(in_ch * width + n_goal, config.hidden_size),
            nn.ReLU(),
            nn.Linear(config.hidden_size, config.hidden_size),
            nn.ReLU(),
        )
        self.direction_head = nn.Linear(config.hidden_size, N_BINS)
        self.speed_head = nn.Linear(config.hidden_size, 1)
        nn.init.zeros_(self.direction_head.weight)  # start as "head straight at the goal"
        with torch.no_grad():
            self.direction_head.bias.zero_()
            self.direction_head.bias[0] = 2.0
        # The constant geometry is small and computed on the CPU (also when the network is
        # built on the "meta" device to read its shapes; .to() moves it with the rest).
        with torch.device("cpu"):
            self._register_geometry(config)

    def _register_geometry(self, config: PlusConfig) -> None:
        """Constant tensors (not saved): beam directions, speed levels, interpolation."""
        rad = config.beam_centres_deg() * DEG
        units = torch.stack([torch.cos(rad), torch.sin(rad)], dim=-1)  # (nb, 2) goal frame
        self.register_buffer("beam_units", units, persistent=False)
        self.register_buffer(
            "across_units", torch.stack([-units[:, 1], units[:, 0]], dim=-1), persistent=False
        )
        self.register_buffer("beams", torch.arange(N_BINS), persistent=False)
        self.register_buffer(
            "pooled_of", torch.arange(N_BINS) // config.beam_pool, persistent=False
        )
        levels = list(config.speed_levels_mps)
        self.register_buffer("levels", torch.tensor(levels), persistent=False)
        # Linear interpolation between speed levels as hat functions (no search, exportable):
        # the weight of level l rises from level l-1 to l and falls from l to l+1.
        inverse_gaps = [1.0 / (b - a) for a, b in itertools.pairwise(levels)]
        big = 1e6
        self.register_buffer(
            "previous", torch.tensor([levels[0] - 1.0, *levels[:-1]]), persistent=False
        )
        self.register_buffer(
            "following", torch.tensor([*levels[1:], levels[-1] + 1.0]), persistent=False
        )
        self.register_buffer("rising", torch.tensor([big, *inverse_gaps]), persistent=False)
        self.register_buffer("falling", torch.tensor([*inverse_gaps, big]), persistent=False)
        self._register_clearance_geometry(config)
        # goal_cone_deg: the score added to each relative heading bin (0 inside the cone, a
        # large negative number outside; bin r's centre is r + 0.5 degrees from the goal)
        relative_deg = torch.remainder(torch.arange(N_BINS) + 0.5 + 180.0, 360.0) - 180.0
        cone = config.goal_cone_deg if config.goal_cone_deg is not None else 360.0
        outside = (relative_deg.abs() > cone).to(torch.float32) * -1e9
        self.register_buffer("cone_score", outside, persistent=False)

    def _register_clearance_geometry(self, config: PlusConfig) -> None:
        """Constant tensors (not saved) of :meth:`clearance`, computed once with the operations
        it would otherwise repeat at every call (so its results are the same, bit for bit).

        ``r`` is the robot's position after each step of the horizon walking along each pooled
        beam at each speed level (column ``beam * n_levels + level``): ``robot_cross_m``
        (horizon_steps, 2, 2, n_beams * n_levels) holds ``-2 r`` (twice: against the people and
        against the walls), ``robot_sq_m2`` (horizon_steps, 1, n_beams * n_levels) ``|r|^2``.
        ``horizon_s`` (horizon_steps, 1, 1, 1) is the time of each step; ``gap_offset_m`` and
        ``static_bonus_m`` (2, 1, 1), for people and walls, what turns a centre distance into a
        gap (- contact) and what a gap counts for (+ safety_margin_m - wall_margin_m, walls)."""
        steps = range(1, config.horizon_steps + 1)
        robot = torch.stack(
            [
                (
                    (step * config.step_s * self.levels)[None, :, None]
                    * self.beam_units[:, None, :]
                ).reshape(-1, 2)
                for step in steps
            ]
        )
        # -2 r.p is exactly -2 times r.p (a power of two), in the matrix product
        cross_m = (-2.0 * robot).transpose(1, 2)[:, None].expand(-1, 2, -1, -1)
        self.register_buffer("robot_cross_m", cross_m, persistent=False)
        self.register_buffer("robot_sq_m2", (robot * robot).sum(-1)[:, None, :], persistent=False)
        horizon_s = torch.tensor([step * config.step_s for step in steps])[:, None, None, None]
        self.register_buffer("horizon_s", horizon_s, persistent=False)
        offset_m = torch.tensor([config.contact_m, config.wall_contact_m])[:, None, None]
        self.register_buffer("gap_offset_m", offset_m, persistent=False)
        bonus_m = torch.tensor([0.0, config.safety_margin_m - config.wall_margin_m])[:, None, None]
        self.register_buffer("static_bonus_m", bonus_m, persistent=False)

    # ------------------------------------------------------------------ goal frame, heads
    def heads(
        self, scans_m: torch.Tensor, velocities_mps: torch.Tensor, goal_distance_m: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Outputs on goal-frame inputs: ``scans_m`` (B, history, 360) raw metres, beam 0 at
        the goal, newest first; ``velocities_mps`` (B, history - 1, 2) the robot's velocities
        after each earlier scan, newest first, goal frame; ``goal_distance_m`` (B,).

        Returns direction logits (B, 360) relative to the goal bearing, the speed (B,) in m/s
        (unclipped), person logits (B, n_beams) and person velocities (B, n_beams, 2) in m/s
        (along and across each pooled beam).
        """
        return self._heads_on_pooled(self.view_pooled(scans_m), velocities_mps, goal_distance_m)

    def view_pooled(self, scans_m: torch.Tensor) -> torch.Tensor:
        """(..., 360) goal-frame ranges -> (..., n_beams): clipped to the view, min-pooled."""
        return min_pool(within_view(scans_m, self.config.view_range_m), self.config.beam_pool)

    def _heads_on_pooled(
        self, pooled: torch.Tensor, velocities_mps: torch.Tensor, goal_distance_m: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """:meth:`heads` on the scans already clipped and pooled (:meth:`view_pooled`)."""
        c = self.config
        channels = [
            torch.reciprocal(1.0 + pooled / c.near_scale_m),  # 1 / (1 + d / near_scale_m)
            torch.clamp(pooled, max=c.linear_range_m) / c.linear_range_m,
        ]
        if c.history > 1:
            channels.append(_components(velocities_mps, self.beam_units))  # along every beam
            channels.append(_components(velocities_mps, self.across_units))  # across
        h = torch.cat(channels, dim=1)
        k = c.kernel_size
        for conv, dilation in zip(self.trunk, c.trunk_dilations, strict=True):
            h = torch.relu(self.circular_conv(conv, h, dilation * (k // 2)))
        seen = self.perception(h)  # (B, 3, n_beams)
        for conv in self.branch:
            h = torch.relu(self.circular_conv(conv, h, k // 2))
        d = goal_distance_m[:, None]
        goal = [torch.clamp(d, max=20.0) / 20.0, torch.log1p(d) / 3.0, torch.reciprocal(1.0 + d)]
        if c.pace_features:
            goal.append(crowd_pace(seen.detach(), pooled[:, 0], c))
        z = self.fc(torch.cat([h.flatten(1), *goal], dim=1))
        return (
            self.direction_head(z),
            self.speed_head(z)[:, 0],
            seen[:, 0],
            seen[:, 1:].transpose(1, 2),
        )

    @staticmethod
    def circular_conv(conv: nn.Module, x: torch.Tensor, pad: int) -> torch.Tensor:
        """``conv`` on ``x`` padded circularly by ``pad`` (the fast batch-1 step,
        :mod:`deepmotion.models.fast_plus`, does both in one)."""
        return conv(circular_pad(x, pad))

    def clearance(
        self, person_prob: torch.Tensor, person_velocity_mps: torch.Tensor, pooled_m: torch.Tensor
    ) -> torch.Tensor:
        """Clearances (B, n_beams, n_levels) in metres, clipped to ``[0, max_clearance_m]``: for
        each pooled beam direction and speed level, the smallest gap over the horizon to the
        beams seen as people (centre one radius behind the return, walking on at their
        velocity: gap = centre distance - ``contact_m``) and to the other returns (static:
        gap = distance - ``wall_contact_m``, counted with its own margin ``wall_margin_m``:
        a static gap ``g`` counts as ``g + safety_margin_m - wall_margin_m``).

        ``person_prob`` (B, n_beams), ``person_velocity_mps`` (B, n_beams, 2) along/across,
        ``pooled_m`` (B, n_beams) the current pooled ranges, goal frame."""
        nb = self.config.n_beams
        points, points_sq, hide = self.clearance_points(person_prob, person_velocity_mps, pooled_m)
        nearest_sq = None  # (2, B, nb * L): squared distances to the nearest person and wall
        for step_points, step_points_sq, robot_sq, robot_cross in zip(
            points.unbind(0), points_sq.unbind(0), self.robot_sq_m2, self.robot_cross_m, strict=True
        ):
            # |p|^2 + |r|^2 - 2 p.r (2, B nb, nb * L) in place, the one large tensor (robot
            # positions innermost: the minimum over the points is one over rows)
            sq = step_points_sq + robot_sq
            sq.baddbmm_(step_points, robot_cross)
            sq.add_(hide)
            step_sq = sq.unflatten(1, (-1, nb)).amin(dim=2)
            nearest_sq = step_sq if nearest_sq is None else torch.minimum(nearest_sq, step_sq)
        return self.clearance_from_nearest(nearest_sq)

    def clearance_points(
        self, person_prob: torch.Tensor, person_velocity_mps: torch.Tensor, pooled_m: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """What :meth:`clearance` measures against (its arguments): the points (steps, 2,
        B nb, 2) at every step, the people walking on at their velocity, then the walls where
        they are; their squared norms (steps, 2, B nb, 1); and ``hide`` (2, B nb, 1), the
        squared metres that take a point of the other kind out of each minimum."""
        c = self.config
        units = self.beam_units
        is_person = person_prob > c.person_threshold
        centres = (pooled_m + c.person_radius_m)[..., None] * units  # (B, nb, 2)
        velocity = (
            person_velocity_mps[..., :1] * units + person_velocity_mps[..., 1:] * self.across_units
        )
        walls = pooled_m[..., None] * units  # (B, nb, 2): the returns themselves
        # The points (steps, 2, B nb, 2) at every step: the people walking on at their
        # velocity, then the walls where they are.
        people = centres + self.horizon_s * velocity
        points = torch.stack([people, walls.expand_as(people)], dim=1).flatten(2, 3)
        points_sq = (points * points).sum(-1, keepdim=True)
        far = 1e6  # squared metres added to the points of the other kind
        # (2, B nb, 1): among the people, the beams that are not; among the walls, the people
        hide = (torch.stack([~is_person, is_person]).to(pooled_m.dtype) * far).reshape(2, -1, 1)
        return points, points_sq, hide

    def clearance_from_nearest(self, nearest_sq: torch.Tensor) -> torch.Tensor:
        """Clearances (B, n_beams, n_levels) from the squared distances (2, B, nb * L) to the
        nearest person and wall over the horizon: gaps, the walls' margin, clipped."""
        c = self.config
        gap = torch.sqrt(torch.clamp(nearest_sq, min=0.0)) - self.gap_offset_m
        gap = (gap + self.static_bonus_m).amin(dim=0)  # the nearer of the person and the wall
        return torch.clamp(gap.reshape(-1, c.n_beams, c.n_levels), 0.0, c.max_clearance_m)

    def clearance_at_speed(
        self, clearance_m: torch.Tensor, speed_mps: torch.Tensor
    ) -> torch.Tensor:
        """Clearances (B, n_beams) in metres at speeds (B,), interpolated linearly between
        the speed levels (held at the last level beyond it)."""
        v = torch.clamp(speed_mps, min=0.0, max=self.config.speed_levels_mps[-1])[:, None]
        rise = self.rising * (v - self.previous)
        fall = self.falling * (self.following - v)
        weight = torch.clamp(torch.minimum(rise, fall), 0.0, 1.0)  # (B, levels)
        return torch.matmul(clearance_m, weight.unsqueeze(2))[..., 0]

    def decide(
        self, logits: torch.Tensor, speed_mps: torch.Tensor, clearance_m: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Decision scores (B, 360) relative to the goal bearing and the speed (B,) m/s."""
        c = self.config
        speed = torch.clamp(speed_mps, min=0.0, max=c.max_speed_mps)
        at_speed = self.clearance_at_speed(clearance_m, speed)  # (B, n_beams)
        score = torch.log_softmax(logits, dim=-1)
        if c.goal_cone_deg is not None:
            score = score + self.cone_score
        if c.safety_weight == 0:
            return score, speed
        penalty = c.safety_weight * SCORE_PER_M * torch.relu(c.safety_margin_m - at_speed)
        # every heading bin takes the penalty of its pooled beam (bin r: beam r // beam_pool)
        score = (score.unflatten(1, (c.n_beams, c.beam_pool)) - penalty[..., None]).flatten(1)
        if not c.slow_down:
            return score, speed
        best_beam = self.pooled_of[torch.argmax(score, dim=-1)]
        per_level = torch.gather(
            clearance_m, 1, best_beam[:, None, None].expand(-1, 1, c.n_levels)
        )[:, 0]
        short = torch.gather(at_speed, 1, best_beam[:, None])[:, 0] < c.safety_margin_m
        levels = self.levels[None, :]
        usable = (levels < speed[:, None]) & (per_level >= c.safety_margin_m)
        fastest = torch.where(usable, levels, -1.0).max(dim=1).values
        roomiest = levels[0][torch.argmax(per_level, dim=1)]
        fallback = torch.where(fastest >= 0, fastest, roomiest)
        return score, torch.where(short, torch.minimum(fallback, speed), speed)

    def hidden_shape(self) -> tuple[int, ...] | None:
        # the previous history - 1 scans (world frame), each with a "filled" flag (column 360)
        # and the velocity commanded after it (columns 361, 362: m/s, world frame)
        return (max(self.config.history - 1, 1), N_BINS + 3)

    def speed_output(self) -> tuple[nn.Linear, int]:
        return self.speed_head, 0

    # ------------------------------------------------------------------ the policy step
    def goal_frame_inputs(
        self, state: torch.Tensor, hidden: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """From the state (B, 2, 721) and the state kept: the goal-frame scans (B, history,
        360) and velocities (B, history - 1, 2), the goal distance (B,) and the goal bin (B,).
        A slot not yet filled (the first steps of an episode) repeats the oldest scan and has
        zero velocity, as the paper's state repeats ``z_0``."""
        n = state.shape[0]
        current = state[:, 1, SCAN_COLUMNS]
        if hidden is None:
            hidden = self.initial_hidden(n)
        kept = hidden[:, : self.config.history - 1]  # the slots in use, newest first
        filled = kept[..., N_BINS : N_BINS + 1] > 0.5  # (B, history - 1, 1)
        scans = [current]
        slots = zip(filled.unbind(1), kept[..., :N_BINS].unbind(1), strict=True)
        for slot_filled, slot_scan in slots:
            scans.append(torch.where(slot_filled, slot_scan, scans[-1]))
        world = torch.stack(scans, dim=1)  # (B, history, 360), newest first
        goal_bin = torch.argmax(state[:, 1, TARGET_COLUMNS], dim=-1)
        index = torch.remainder(goal_bin.unsqueeze(1) + self.beams, N_BINS)  # (B, 360)
        rel = torch.gather(world, 2, index.unsqueeze(1).expand(-1, self.config.history, -1))
        if self.config.history > 1:
            velocities = torch.where(filled, kept[..., N_BINS + 1 :], 0.0)  # (B, history - 1, 2)
            rel_velocities = _rotate(velocities, -goal_bin)
        else:
            rel_velocities = current.new_zeros((n, 0, 2))
        return rel, rel_velocities, state[:, 1, DISTANCE_COLUMN], goal_bin

    def next_hidden(
        self,
        state: torch.Tensor,
        hidden: torch.Tensor | None,
        heading_deg: torch.Tensor,
        speed_mps: torch.Tensor,
    ) -> torch.Tensor:
        """The state kept after this step: the current scan (filled) and the velocity
        commanded now, in front of the older slots."""
        if hidden is None:
            hidden = self.initial_hidden(state.shape[0])
        rad = heading_deg * DEG
        velocity = speed_mps[:, None] * torch.stack([torch.cos(rad), torch.sin(rad)], dim=1)
        current = state[:, 1, SCAN_COLUMNS]
        newest = torch.cat([current, torch.ones_like(current[:, :1]), velocity], dim=1)[:, None]
        return torch.cat([newest, hidden[:, :-1]], dim=1) if hidden.shape[1] > 1 else newest

    def step_goal_frame(
        self, rel: torch.Tensor, velocities: torch.Tensor, distance: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Decision scores (B, 360) relative to the goal bearing and the speed, from goal-frame
        inputs (the part of a step that does not depend on the world frame)."""
        pooled = self.view_pooled(rel)  # (B, history, n_beams), once for both uses
        logits, speed, person_logit, person_velocity = self._heads_on_pooled(
            pooled, velocities, distance
        )
        person_prob = torch.sigmoid(person_logit)
        clearance = self.clearance(person_prob, person_velocity, pooled[:, 0])
        if self.config.follow_pace:
            speed = walkers_pace(speed, person_prob, person_velocity, pooled[:, 0], self.config)
        return self.decide(logits, speed, clearance)

    def forward(
        self,
        state: torch.Tensor,
        hidden: torch.Tensor | None = None,
        *,
        lengths: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        if state.dim() == 4:  # sequences (B, T, 2, 721): step through time
            outputs = []
            for t in range(state.shape[1]):
                logits, speed, hidden = self.forward(state[:, t], hidden)
                outputs.append((logits, speed))
            logits = torch.stack([o[0] for o in outputs], dim=1)
            return logits, torch.stack([o[1] for o in outputs], dim=1), hidden
        if state.dim() != 3:
            raise ValueError(
                f"expected a state (B, 2, 721) or (B, T, 2, 721), got {tuple(state.shape)}"
            )
        rel, velocities, distance, goal_bin = self.goal_frame_inputs(state, hidden)
        score, speed = self.step_goal_frame(rel, velocities, distance)
        # world bin w holds the score of relative bin w - g; the heading is its centre
        index = torch.remainder(self.beams - goal_bin.unsqueeze(1), N_BINS)
        world = torch.gather(score, 1, index)
        heading_deg = torch.argmax(world, dim=-1).to(world.dtype) + 0.5
        return world, speed, self.next_hidden(state, hidden, heading_deg, speed)
