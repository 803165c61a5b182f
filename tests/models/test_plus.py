"""deepmotion_plus: the goal frame is an exact symmetry, the state it keeps, the clearance and
the decision."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from deepmotion.errors import DeepMotionError
from deepmotion.models.plus import PlusConfig, PlusNet, min_pool
from tests.models.tiny import TINY


def _net(seed: int = 0, **changes) -> PlusNet:
    torch.manual_seed(seed)
    net = PlusNet(dataclasses.replace(TINY["deepmotion_plus"], **changes)).eval()
    with torch.no_grad():  # random weights everywhere, so every input matters
        for p in net.parameters():
            p.normal_(0.0, 0.3)
    return net


def _state(rng: np.random.Generator, goal_bin: int, batch: int = 1) -> torch.Tensor:
    state = np.zeros((batch, 2, 721), np.float32)
    state[:, :, :360] = rng.uniform(0.3, 12.0, (batch, 2, 360))
    state[:, :, 360 + goal_bin] = 1.0
    state[:, :, 720] = 7.5
    return torch.from_numpy(state)


def _rotate_state(state: torch.Tensor, k: int) -> torch.Tensor:
    """The state of the scene rotated by k degrees: scans and target shifted by k bins."""
    out = state.clone()
    out[..., :360] = torch.roll(state[..., :360], k, dims=-1)
    out[..., 360:720] = torch.roll(state[..., 360:720], k, dims=-1)
    return out


def _rotate_hidden(hidden: torch.Tensor, k: int) -> torch.Tensor:
    out = hidden.clone()
    out[..., :360] = torch.roll(hidden[..., :360], k, dims=-1)
    a = np.radians(k)
    vx, vy = hidden[..., 361], hidden[..., 362]
    out[..., 361] = np.cos(a) * vx - np.sin(a) * vy
    out[..., 362] = np.sin(a) * vx + np.cos(a) * vy
    return out


@pytest.mark.parametrize("k", [1, 37, 90, 359])
@pytest.mark.parametrize("changes", [{}, {"pace_features": True}, {"follow_pace": True}])
def test_a_rotated_scene_gives_the_rotated_action(k: int, changes: dict) -> None:
    """Rotating the world by k whole degrees rotates the decision by k bins, exactly, and
    leaves the speed unchanged, over several steps with the state the network keeps (with
    the pace features and the pace-following decision too)."""
    net = _net(**changes)
    rng = np.random.default_rng(k)
    hidden, hidden_rot = None, None
    for step in range(4):
        state = _state(rng, goal_bin=int(rng.integers(360)))
        with torch.no_grad():
            scores, speed, hidden = net(state, hidden)
            scores_rot, speed_rot, hidden_rot = net(_rotate_state(state, k), hidden_rot)
        torch.testing.assert_close(scores_rot, torch.roll(scores, k, dims=-1), atol=1e-4, rtol=0)
        torch.testing.assert_close(speed_rot, speed, atol=1e-5, rtol=0)
        assert int(scores_rot.argmax()) == (int(scores.argmax()) + k) % 360, step
        torch.testing.assert_close(hidden_rot, _rotate_hidden(hidden, k), atol=1e-4, rtol=0)


def test_the_kept_state_holds_the_scans_and_the_commanded_velocities() -> None:
    net = _net()
    rng = np.random.default_rng(0)
    history = net.config.history
    first = _state(rng, goal_bin=10)
    rel, velocities, distance, goal_bin = net.goal_frame_inputs(first, None)
    # At the first step every slot repeats the current scan (the paper's z_0 twice) and the
    # robot has not moved yet.
    for k in range(history):
        torch.testing.assert_close(rel[:, k], torch.roll(first[:, 1, :360], -10, dims=-1))
    assert torch.count_nonzero(velocities) == 0 and int(goal_bin) == 10
    assert float(distance) == pytest.approx(7.5)
    with torch.no_grad():
        scores, speed, hidden = net(first)
    heading = np.radians(int(scores.argmax()) + 0.5)
    torch.testing.assert_close(hidden[0, 0, :360], first[0, 1, :360])
    assert float(hidden[0, 0, 360]) == 1.0
    expected = float(speed) * np.array([np.cos(heading), np.sin(heading)])
    np.testing.assert_allclose(hidden[0, 0, 361:].numpy(), expected, atol=1e-5)
    assert torch.count_nonzero(hidden[0, 1:]) == 0  # older slots still empty
    # Next step: the previous scan comes back in slot 1, the velocity is the one commanded.
    second = _state(rng, goal_bin=10)
    rel, velocities, _, _ = net.goal_frame_inputs(second, hidden)
    torch.testing.assert_close(rel[:, 1], torch.roll(first[:, 1, :360], -10, dims=-1))
    a = np.radians(-10)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    np.testing.assert_allclose(velocities[0, 0].numpy(), rot @ expected, atol=1e-5)


def _quiet_world(config: PlusConfig, person_at_m: float | None) -> tuple[torch.Tensor, ...]:
    """Perception outputs for one robot in empty space (all returns at 30 m) with, optionally,
    a person straight ahead (goal frame, pooled beam 0) walking towards the robot at 1 m/s."""
    nb = config.n_beams
    pooled = torch.full((1, nb), 30.0)
    prob = torch.zeros(1, nb)
    velocity = torch.zeros(1, nb, 2)
    if person_at_m is not None:
        pooled[0, 0] = person_at_m
        prob[0, 0] = 1.0
        velocity[0, 0, 0] = -1.0  # along the beam, towards the robot
    return prob, velocity, pooled


def test_clearance_of_a_person_walking_head_on_is_the_closed_form() -> None:
    config = PlusConfig(beam_pool=4, horizon_steps=3, step_s=0.4)
    net = PlusNet(config)
    prob, velocity, pooled = _quiet_world(config, person_at_m=2.8)  # centre at 3.0 m
    clearance = net.clearance(prob, velocity, pooled)
    # Walking at the person at 1 m/s: after 3 steps the centres are 3.0 - 2 * 1.2 = 0.6 m
    # apart (the beam points 1.5 degrees off the person's bearing: a few mm), gap 0.2 m.
    level_1mps = config.speed_levels_mps.index(1.0)
    assert float(clearance[0, 0, level_1mps]) == pytest.approx(0.2, abs=0.01)
    # Standing still: the person comes to 3.0 - 1.2 = 1.8 m, gap 1.4 m.
    assert float(clearance[0, 0, 0]) == pytest.approx(1.4, abs=0.01)
    # Walking away (beam half-way round) keeps the full clearance.
    assert float(clearance[0, config.n_beams // 2, level_1mps]) == config.max_clearance_m
    # Nobody there: everything clear.
    empty = net.clearance(*_quiet_world(config, person_at_m=None))
    assert torch.all(empty == config.max_clearance_m)


def test_static_returns_are_kept_at_their_own_margin() -> None:
    config = PlusConfig()
    net = PlusNet(config)
    prob, velocity, pooled = _quiet_world(config, person_at_m=None)
    pooled[0, 0] = 0.6  # a wall 0.6 m ahead
    clearance = net.clearance(prob, velocity, pooled)
    level_1mps = config.speed_levels_mps.index(1.0)
    # Walking into it: after 1 step the robot is 0.2 m from the wall, gap 0, which counts as
    # 0 + safety_margin - wall_margin = 0.25: short of the margin by the wall's own margin.
    assert float(clearance[0, 0, level_1mps]) == pytest.approx(0.25, abs=1e-5)
    # Standing still 0.6 m from a wall leaves 0.4 m, which counts as 0.4 + 0.3 - 0.05.
    assert float(clearance[0, 0, 0]) == pytest.approx(0.65, abs=1e-4)


def test_the_decision_steps_aside_for_a_person_ahead_and_not_without() -> None:
    config = PlusConfig()
    net = PlusNet(config).eval()
    logits = torch.zeros(1, 360)
    logits[0, 0] = 3.0  # the direction head wants the goal bearing
    speed = torch.tensor([1.2])
    clear = net.clearance(*_quiet_world(config, person_at_m=None))
    score, _ = net.decide(logits, speed, clear)
    assert int(score.argmax()) == 0
    blocked = net.clearance(*_quiet_world(config, person_at_m=1.5))
    score, _ = net.decide(logits, speed, blocked)
    chosen = int(score.argmax())
    assert chosen != 0 and min(chosen, 360 - chosen) >= 4  # at least one pooled beam aside
    # Without the safety term the decision is the direction head's.
    unsafe = PlusNet(dataclasses.replace(config, safety_weight=0.0))
    assert int(unsafe.decide(logits, speed, blocked)[0].argmax()) == 0


def test_slowing_down_drops_to_a_safe_speed_level() -> None:
    config = PlusConfig(slow_down=True, safety_weight=0.5)
    net = PlusNet(config)
    logits = torch.full((1, 360), -10.0)
    logits[0, 0] = 10.0  # so sure of the goal bearing that no safety penalty turns it
    # A person 3.2 m ahead walking towards the robot: at 1.5 m/s the centres come to 0.2 m
    # within 3 steps; at 1 m/s they stay 0.8 m apart (gap 0.4 m, above the margin).
    blocked = net.clearance(*_quiet_world(config, person_at_m=3.0))
    _, speed = net.decide(logits, torch.tensor([1.5]), blocked)
    assert float(speed) == pytest.approx(1.0)
    clear = net.clearance(*_quiet_world(config, person_at_m=None))
    _, speed = net.decide(logits, torch.tensor([1.5]), clear)
    assert float(speed) == pytest.approx(1.5)


def _reference_clearance(
    net: PlusNet, prob: torch.Tensor, velocity_mps: torch.Tensor, pooled_m: torch.Tensor
) -> torch.Tensor:
    """The clearance computed plainly: step by step and kind by kind, ``|r|^2 + |p|^2 - 2 r.p``
    for every robot position ``r`` and point ``p``, the points of the other kind 1e6 m^2 away."""
    c = net.config
    units = net.beam_units
    is_person = prob > c.person_threshold
    centres = (pooled_m + c.person_radius_m)[..., None] * units
    velocity = velocity_mps[..., :1] * units + velocity_mps[..., 1:] * net.across_units
    walls = pooled_m[..., None] * units

    def nearest_sq(robot: torch.Tensor, points: torch.Tensor, hidden: torch.Tensor) -> torch.Tensor:
        sq = (
            (robot * robot).sum(-1)[None, :, None]
            + (points * points).sum(-1)[:, None, :]
            - 2.0 * torch.einsum("rc,bpc->brp", robot, points)
        )
        return (sq + hidden.to(sq.dtype)[:, None, :] * 1e6).amin(dim=-1)

    people_sq, walls_sq = [], []
    for step in range(1, c.horizon_steps + 1):
        robot = ((step * c.step_s * net.levels)[None, :, None] * units[:, None, :]).reshape(-1, 2)
        people_sq.append(nearest_sq(robot, centres + step * c.step_s * velocity, ~is_person))
        walls_sq.append(nearest_sq(robot, walls, is_person))
    people_gap = torch.sqrt(torch.clamp(torch.stack(people_sq).amin(0), min=0.0)) - c.contact_m
    walls_gap = torch.sqrt(torch.clamp(torch.stack(walls_sq).amin(0), min=0.0)) - c.wall_contact_m
    gap = torch.minimum(people_gap, walls_gap + (c.safety_margin_m - c.wall_margin_m))
    return torch.clamp(gap.reshape(-1, c.n_beams, c.n_levels), 0.0, c.max_clearance_m)


def _random_perception(
    config: PlusConfig, batch: int, seed: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Person probabilities, velocities (some fast) and pooled ranges (some near)."""
    gen = torch.Generator().manual_seed(seed)
    nb = config.n_beams
    prob = torch.rand(batch, nb, generator=gen)
    velocity = torch.randn(batch, nb, 2, generator=gen) * torch.tensor([0.5, 3.0, 30.0])[seed % 3]
    pooled = torch.rand(batch, nb, generator=gen) * 29.5 + 0.3
    pooled[:, ::5] = torch.rand(batch, len(range(0, nb, 5)), generator=gen) * 0.8 + 0.05
    return prob, velocity, pooled


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"beam_pool": 1, "horizon_steps": 1},
        {"beam_pool": 8, "horizon_steps": 5, "speed_levels_mps": (0.0, 0.3, 1.1)},
        {"beam_pool": 60, "speed_levels_mps": (0.0, 1.0)},  # tiny products: another kernel
    ],
)
@pytest.mark.slow
def test_the_clearance_is_the_plain_computation_bit_for_bit(changes: dict) -> None:
    """The clearance precomputes the robot's positions and does every step's distances in one
    product; the result is the plain computation's, exactly, at any batch size."""
    config = dataclasses.replace(PlusConfig(), **changes)
    net = PlusNet(config)
    for seed, batch in enumerate((1, 2, 7, 64)):
        prob, velocity, pooled = _random_perception(config, batch, seed)
        for p in (prob, torch.zeros_like(prob), torch.ones_like(prob)):
            expected = _reference_clearance(net, p, velocity, pooled)
            assert torch.equal(net.clearance(p, velocity, pooled), expected), (batch, seed)


def test_a_row_of_the_clearance_and_the_decision_does_not_depend_on_the_batch() -> None:
    config = PlusConfig(slow_down=True)
    net = PlusNet(config)
    prob, velocity, pooled = _random_perception(config, 64, seed=4)
    clearance = net.clearance(prob, velocity, pooled)
    logits = torch.randn(64, 360, generator=torch.Generator().manual_seed(5))
    speed = torch.linspace(-0.5, 3.0, 64)
    score, slowed = net.decide(logits, speed, clearance)
    for row in (0, 17, 63):
        one = slice(row, row + 1)
        assert torch.equal(net.clearance(prob[one], velocity[one], pooled[one]), clearance[one])
        row_score, row_speed = net.decide(logits[one], speed[one], clearance[one])
        assert torch.equal(row_score, score[one]) and torch.equal(row_speed, slowed[one])


def test_the_decision_penalises_every_bin_by_its_pooled_beam() -> None:
    config = PlusConfig()
    net = PlusNet(config)
    prob, velocity, pooled = _random_perception(config, 3, seed=1)
    clearance = net.clearance(prob, velocity, pooled)
    logits = torch.randn(3, 360, generator=torch.Generator().manual_seed(2))
    speed = torch.tensor([0.3, 1.2, 2.2])
    at_speed = net.clearance_at_speed(clearance, speed)
    expected = torch.log_softmax(logits, dim=-1) - config.safety_weight * 10.0 * torch.relu(
        config.safety_margin_m - at_speed[:, torch.arange(360) // config.beam_pool]
    )
    assert torch.equal(net.decide(logits, speed, clearance)[0], expected)
    # the interpolation between speed levels: hat functions, one product
    v = torch.clamp(speed, 0.0, config.speed_levels_mps[-1])[:, None]
    rise, fall = net.rising * (v - net.previous), net.falling * (net.following - v)
    weight = torch.clamp(torch.minimum(rise, fall), 0.0, 1.0)
    assert torch.equal(at_speed, torch.einsum("bnl,bl->bn", clearance, weight))
    torch.testing.assert_close(weight.sum(dim=1), torch.ones(3))


@pytest.mark.parametrize("shape", [(1, 1), (1, 2), (1, 3), (2, 2), (64, 3)])
def test_the_velocity_components_are_the_einsum(shape: tuple[int, int]) -> None:
    """(Small products take another kernel than large ones: the helper has to match both.)"""
    from deepmotion.models.plus import _components

    net = PlusNet()
    velocities = torch.randn(*shape, 2, generator=torch.Generator().manual_seed(shape[0]))
    for units in (net.beam_units, net.across_units):
        expected = torch.einsum("bkc,nc->bkn", velocities, units)
        assert torch.equal(_components(velocities, units), expected)


def test_the_constant_geometry_is_not_in_the_checkpoint() -> None:
    net = _net()
    saved = set(net.state_dict())
    assert saved == {name for name, _ in net.named_parameters()}
    PlusNet(net.config).load_state_dict(net.state_dict(), strict=True)


def test_min_pool_keeps_the_nearest_return_of_each_group() -> None:
    scans = torch.arange(360, dtype=torch.float32).flip(0)[None, None]
    pooled = min_pool(scans, 4)
    assert pooled.shape == (1, 1, 90)
    assert float(pooled[0, 0, 0]) == 356.0 and float(pooled[0, 0, -1]) == 0.0


def test_bad_config_is_a_clear_error() -> None:
    with pytest.raises(DeepMotionError, match="beam_pool"):
        PlusConfig(beam_pool=7)
    with pytest.raises(DeepMotionError, match="speed_levels"):
        PlusConfig(speed_levels_mps=(0.5, 1.0))
    with pytest.raises(DeepMotionError, match="wall_margin"):
        PlusConfig(wall_margin_m=0.5, safety_margin_m=0.3)


def test_returns_beyond_the_view_range_do_not_change_a_step() -> None:
    """With ``view_range_m`` what lies farther away (the far walls that tell one scene from
    another) changes nothing: the same decision and speed for a scan whose far returns are
    replaced by others, still beyond the view; without it they do change the step."""
    rng = np.random.default_rng(3)
    near = _state(rng, goal_bin=40, batch=3)
    far = near.clone()
    beyond = far[:, :, :360] > 6.0
    far[:, :, :360] = torch.where(beyond, torch.full_like(far[:, :, :360], 29.0), far[:, :, :360])
    assert beyond.any()
    for view, same in ((6.0, True), (None, False)):
        net = _net(view_range_m=view)
        with torch.no_grad():
            a, b = net(near), net(far)
        assert torch.equal(a[0], b[0]) == same and torch.equal(a[1], b[1]) == same


def test_a_view_range_beyond_the_lidar_changes_nothing() -> None:
    """Scans never exceed the LiDAR's range, so a view as long as it is the network without one."""
    rng = np.random.default_rng(4)
    state = _state(rng, goal_bin=200, batch=2)
    with torch.no_grad():
        a = _net(view_range_m=None)(state)
        b = _net(view_range_m=12.0)(state)  # _state's ranges are below 12 m
    for x, y in zip(a, b, strict=True):
        assert torch.equal(x, y)


def test_a_bad_view_range_is_a_clear_error() -> None:
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(DeepMotionError, match="view_range_m"):
            PlusConfig(view_range_m=bad)


@pytest.mark.slow
def test_with_a_6m_view_a_30m_and_a_6m_lidar_drive_the_same_paths(synthetic_scene) -> None:
    """The default view (6 m) reads a 30 m LiDAR's scan as a 6 m LiDAR's: in closed loop the
    same robot walks the same paths with either (so ``reproduce``'s ``deepmotion_plus@6m``
    row is its ``deepmotion_plus`` row), although the two LiDARs' scans differ."""
    from deepmotion.evaluation.runner import ClosedLoop, run_method
    from deepmotion.models.policy import NetworkPolicy
    from deepmotion.simulator.config import SimConfig
    from deepmotion.simulator.lidar import simulate_scan

    assert PlusConfig().view_range_m == 6.0
    ids = synthetic_scene.usable_people[:8]
    starts = [synthetic_scene.track(p) for p in ids]
    far = [
        simulate_scan(synthetic_scene, t.frames[0], t.xy_m[0], exclude=t.person_id) for t in starts
    ]
    assert sum(int((scan > 6.0).sum()) for scan in far) > 100  # the 30 m LiDAR sees farther
    paths = []
    for lidar_m in (30.0, 6.0):
        policy = NetworkPolicy(_net(seed=1, view_range_m=6.0), "deepmotion_plus")
        sim = SimConfig(lidar_range_m=lidar_m, max_steps=30)
        records = run_method(
            ClosedLoop(policy), [synthetic_scene], {synthetic_scene.name: ids}, sim
        )
        paths.append([r.path_xy_m for r in records])
    assert len(paths[0]) == 8 and max(len(p) for p in paths[0]) > 5
    for a, b in zip(*paths, strict=True):
        assert np.array_equal(a, b)


def test_the_pace_features_follow_the_people_seen_and_vanish_alone() -> None:
    from deepmotion.models.plus import crowd_pace

    config = PlusConfig()
    nb = config.n_beams
    seen = torch.full((3, 3, nb), 0.0)
    seen[:, 0] = -20.0  # nobody
    pooled = torch.full((3, nb), config.view_range_m)
    # Row 1: two beams on a person walking 0.8 m/s; row 2: the same person at 1.6 m/s.
    for row, speed in ((1, 0.8), (2, 1.6)):
        seen[row, 0, 10:12] = 20.0
        seen[row, 1, 10:12] = speed
        pooled[row, 10:12] = 3.0
    features = crowd_pace(seen, pooled, config)
    torch.testing.assert_close(features[0], torch.zeros(2), atol=1e-6, rtol=0)
    assert features[1, 0] == pytest.approx(0.4, abs=1e-3)  # 0.8 m/s halved
    assert features[2, 0] == pytest.approx(0.8, abs=1e-3)
    assert features[1, 1] == pytest.approx(np.log1p(1.0), abs=1e-3)  # two beams: one person
    # A person beyond the view is not counted (the beam reads "nothing within view").
    pooled[1, 10:12] = config.view_range_m
    assert crowd_pace(seen, pooled, config)[1].abs().max() < 1e-3
    # Without the features the network is the one it was (old checkpoints load unchanged).
    assert PlusConfig().pace_features is False
    with_pace = PlusNet(PlusConfig(pace_features=True))
    assert with_pace.fc[0].in_features == PlusNet(PlusConfig()).fc[0].in_features + 2


def test_follow_pace_caps_the_speed_at_the_walkers_and_leaves_it_alone() -> None:
    from deepmotion.models.plus import walkers_pace

    config = PlusConfig()
    nb = config.n_beams
    speed = torch.tensor([1.5, 1.5, 1.5, 0.5])
    prob = torch.zeros(4, nb)
    velocity = torch.zeros(4, nb, 2)
    pooled = torch.full((4, nb), config.view_range_m)
    # 1: two people walking 0.8 and 1.0 m/s within view; 2: one standing still;
    # 3: a walker beyond the view; 4: walkers faster than the robot.
    prob[0, 3], velocity[0, 3, 0], pooled[0, 3] = 0.9, 0.8, 2.0
    prob[0, 40], velocity[0, 40, 1], pooled[0, 40] = 0.9, -1.0, 4.0
    prob[1, 5], pooled[1, 5] = 0.9, 1.0
    prob[2, 7], velocity[2, 7, 0] = 0.9, 0.7
    prob[3, 9], velocity[3, 9, 0], pooled[3, 9] = 0.9, 1.2, 3.0
    out = walkers_pace(speed, prob, velocity, pooled, config)
    torch.testing.assert_close(out, torch.tensor([0.9, 1.5, 1.5, 0.5]), atol=1e-5, rtol=0)


def test_a_checkpoint_is_evaluated_with_other_decision_settings_only(tmp_path) -> None:
    from deepmotion.models.checkpoint import load_checkpoint, save_checkpoint

    net = _net()
    path = save_checkpoint(tmp_path / "plus.pt", net, net.config)
    model, meta = load_checkpoint(path, decision={"safety_weight": 1.0, "follow_pace": True})
    assert meta.model_config.safety_weight == 1.0 and meta.model_config.follow_pace
    for name, value in net.state_dict().items():  # the same weights
        torch.testing.assert_close(model.state_dict()[name], value)
    with pytest.raises(DeepMotionError, match="not a decision setting"):
        load_checkpoint(path, decision={"view_range_m": None})
