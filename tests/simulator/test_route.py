"""Routing on the static map (SimConfig.route): a robot shown the route goal walks round a wall
that holds it without; where the goal is in sight (or there is no map) nothing changes."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from deepmotion import load_scene
from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.evaluation.baselines import make_baseline
from deepmotion.simulator import ReplayBatch, SimConfig
from deepmotion.simulator.route import RouteConfig, RouteMap
from tests.helpers import metric_homography, write_scene

PIXEL_M = 0.05
ROWS_PX = 200  # a 20 m x 10 m map
START, GOAL = (8.0, 3.0), (14.0, 7.0)


def _path(points: list[tuple[float, float]], pid: int, step_m: float = 0.5) -> list:
    """Annotation rows of person ``pid`` walking along ``points`` at ``step_m`` per frame."""
    xy = [np.array(points[0])]
    for a, b in itertools.pairwise(points):
        a, b = np.array(a), np.array(b)
        n = max(int(np.ceil(np.linalg.norm(b - a) / step_m)), 1)
        xy += [a + (b - a) * k / n for k in range(1, n + 1)]
    return [(6 * k, pid, float(p[0]), float(p[1])) for k, p in enumerate(xy)]


def _scene(tmp_path: Path, name: str, occupied: np.ndarray | None) -> Scene:
    # person 1 goes round the wall's left end, as a person who knows the place would;
    # person 2 walks in the open below the wall (its goal in sight all along)
    rows = _path([START, (4.5, 4.5), (4.5, 5.5), GOAL], 1)
    rows += _path([(2.0, 1.0), (12.0, 2.0)], 2)
    return load_scene(
        write_scene(tmp_path / name, occupied, metric_homography(PIXEL_M, ROWS_PX), rows)
    )


def _wall(occupied: np.ndarray, x0_m: float, x1_m: float, y_m: float) -> None:
    """A horizontal wall two pixels thick at height ``y_m`` from ``x0_m`` to ``x1_m``."""
    row = ROWS_PX - 1 - int(round(y_m / PIXEL_M))
    occupied[row - 1 : row + 1, int(x0_m / PIXEL_M) : int(x1_m / PIXEL_M)] = True


def walled_scene(tmp_path: Path) -> Scene:
    """A wall at y = 5 m from x = 5 m to the map's right edge, between person 1 and its goal."""
    occ = np.zeros((ROWS_PX, 400), bool)
    _wall(occ, 5.0, 20.0, 5.0)
    return _scene(tmp_path, "walled", occ)


def _drive(scene: Scene, person: int, route: bool) -> tuple[object, np.ndarray]:
    config = SimConfig(route=route)
    batch = ReplayBatch(scene, [person], config)
    policy = make_baseline("straight_line", train_speed_mps=1.0)
    policy.reset(1)
    obs = batch.reset()
    shown = [obs.goal_xy_m[0].copy()]
    while not batch.done:
        obs = batch.step(policy.act(obs))
        shown.append(obs.goal_xy_m[0].copy())
    return batch.records()[0], np.array(shown)


@pytest.mark.slow
def test_a_routed_straight_line_goes_round_the_wall_that_holds_it_without(tmp_path: Path) -> None:
    scene = walled_scene(tmp_path)
    held, _ = _drive(scene, 1, route=False)
    routed, shown = _drive(scene, 1, route=True)
    assert held.end == "timeout"  # walks into the wall and stays there
    assert routed.end == "goal"
    path = np.array(routed.path_xy_m)
    # round the wall's left end (x < 5 m where it crosses y = 5 m), never through the wall
    crossing = path[np.argmax(path[:, 1] > 5.0)]
    assert crossing[0] < 5.0
    # the first goal it is shown points up and to the left (towards the wall's end), at the
    # route's length, longer than the straight line
    first = shown[0] - np.array(START)
    assert first[0] < 0 < first[1]
    assert np.linalg.norm(first) > np.linalg.norm(np.subtract(GOAL, START)) + 1.0
    # once round the end, the goal is in sight: it is shown as it is
    np.testing.assert_array_equal(shown[-2], GOAL)


@pytest.mark.slow
def test_nothing_changes_where_the_goal_is_in_sight_or_there_is_no_map(tmp_path: Path) -> None:
    walled = walled_scene(tmp_path)
    no_map = _scene(tmp_path, "no_map", None)
    for scene, person in ((walled, 2), (no_map, 1), (no_map, 2)):
        plain, routed = (ReplayBatch(scene, [person], SimConfig(route=r)) for r in (False, True))
        a, b = plain.reset(), routed.reset()
        policy = make_baseline("straight_line", train_speed_mps=1.0)
        while not plain.done:
            np.testing.assert_array_equal(a.state, b.state)
            np.testing.assert_array_equal(a.goal_xy_m, b.goal_xy_m)
            a, b = plain.step(policy.act(a)), routed.step(policy.act(b))
        assert routed.done
        np.testing.assert_array_equal(plain.records()[0].path_xy_m, routed.records()[0].path_xy_m)


def test_a_goal_no_route_reaches_is_shown_as_it_is(tmp_path: Path) -> None:
    # the goal inside a closed box: no free cell leads there from the start
    occ = np.zeros((ROWS_PX, 400), bool)
    for y in (6.0, 8.0):
        _wall(occ, 12.0, 16.0, y)
    col0, col1 = int(12.0 / PIXEL_M), int(16.0 / PIXEL_M)
    top, bottom = ROWS_PX - 1 - int(8.0 / PIXEL_M), ROWS_PX - 1 - int(6.0 / PIXEL_M)
    occ[top : bottom + 1, col0 : col0 + 2] = True
    occ[top : bottom + 1, col1 - 2 : col1] = True
    scene = _scene(tmp_path, "boxed", occ)
    route = RouteMap(scene, np.array([GOAL]), RouteConfig(clearance_m=0.0))
    assert not route.in_sight(np.array([START]), np.array([GOAL]))[0]
    np.testing.assert_array_equal(route.route_goals(np.array([START])), [GOAL])


def test_route_config_refuses_bad_lengths() -> None:
    with pytest.raises(DeepMotionError, match="RouteConfig needs"):
        RouteConfig(cell_m=0.0)
    with pytest.raises(DeepMotionError, match="RouteConfig needs"):
        RouteConfig(clearance_m=float("nan"))


@pytest.mark.slow
def test_evaluate_and_render_take_route_and_record_it(tmp_path: Path, capsys) -> None:
    from deepmotion.cli.main import main
    from deepmotion.evaluation.results import load_results

    walled_scene(tmp_path)  # writes tmp_path / "walled"
    data = str(tmp_path / "walled")
    ends = {}
    for route in (False, True):
        out = tmp_path / f"eval_{route}"
        args = ["evaluate", "--method", "straight_line", "--split", "all", "--data", data]
        assert (
            main([*args, "--out", str(out), "--no-figures", *(["--route"] if route else [])]) == 0
        )
        results = load_results(out / "results.json")
        assert results["config"]["sim"]["route"] is route
        title = (out / "results.md").read_text().splitlines()[0]
        assert ("routed on the static map" in title) is route
        episodes = json.loads((out / "episodes.json").read_text())["straight_line"]
        ends[route] = {e["person_id"]: e["end"] for e in episodes}
    assert ends[False][1] == "timeout" and ends[True][1] == "goal"
    assert ends[False][2] == ends[True][2] == "goal"
    gif = tmp_path / "routed.gif"
    args = ["render", "--method", "straight_line", "--data", data, "--person", "1"]
    assert main([*args, "--route", "--speed-mps", "1.0", "--out", str(gif)]) == 0
    assert "person 1: goal after" in capsys.readouterr().out  # unrouted it times out
