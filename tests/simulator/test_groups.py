"""Groups that keep together (``CrowdConfig.group_attraction_per_s2``, off by default): the
recorded spacing of a group's members, and a pushed member pulled back to their companion."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deepmotion import load_scene
from deepmotion.data.scene import Scene
from deepmotion.simulator import SimConfig
from deepmotion.simulator.calibrate import calibrate
from deepmotion.simulator.crowd import CrowdConfig, ReactiveCrowd, plan_crowd
from deepmotion.simulator.groups import group_attraction, recorded_spacing_m
from tests.helpers import write_scene
from tests.simulator.test_crowd import _walk

PAIR_M = 0.8  # the companions walk 0.8 m apart: each 0.4 m from their centroid


def _pair(tmp_path: Path) -> Scene:
    """Persons 1 and 2 walk +x side by side (y = 0 and 0.8) at 1.25 m/s, annotated as a group;
    person 3 walks alone far away."""
    rows = _walk(1, (0.0, 0.0), (0.5, 0.0), 30) + _walk(2, (0.0, PAIR_M), (0.5, 0.0), 30)
    rows += _walk(3, (0.0, 20.0), (0.5, 0.0), 30)
    folder = write_scene(tmp_path / "pair", None, np.eye(3), rows)
    (folder / "groups.txt").write_text("1 2\n")
    return load_scene(folder)


def test_the_recorded_spacing_is_the_distance_to_the_groups_centroid(tmp_path: Path) -> None:
    scene = _pair(tmp_path)
    ids = np.array([1, 2, 3])
    spacing = recorded_spacing_m(scene, ids, np.array([0, 0, -1]))
    assert spacing[:2] == pytest.approx([PAIR_M / 2, PAIR_M / 2])
    assert np.isnan(spacing[2])  # in no group
    plan = plan_crowd(scene, np.array([0]), np.array([-1]), 40, CrowdConfig())
    by_id = dict(zip(plan.ids[0].tolist(), plan.group_spacing_m[0].tolist(), strict=True))
    assert by_id[1] == pytest.approx(PAIR_M / 2) and np.isnan(by_id[3])


def test_the_attraction_acts_only_beyond_the_recorded_spacing() -> None:
    xy = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    others = np.array([[[0.0, 0.6]], [[0.0, 2.0]], [[0.0, 2.0]]])
    companions = np.array([[True], [True], [False]])
    spacing = np.array([0.4, 0.4, 0.4])
    pull = group_attraction(xy, others, companions, spacing, 2.0)
    assert np.all(pull[0] == 0.0)  # 0.3 m from the centroid: within the recorded 0.4 m
    assert pull[1] == pytest.approx([0.0, 2.0 * (1.0 - 0.4)])  # 1 m from it: pulled 0.6 m
    assert np.all(pull[2] == 0.0)  # a stranger pulls nobody


def _pushed(scene: Scene, config: CrowdConfig, push_at: int = 5, steps: int = 20) -> np.ndarray:
    """The distance between persons 1 and 2 per step, person 2 pushed sideways (+y, 2 m/s)
    at step ``push_at``."""
    plan = plan_crowd(scene, np.array([0]), np.array([-1]), steps, config)
    crowd = ReactiveCrowd(scene, plan, config, SimConfig())
    one, two = (int(np.flatnonzero(plan.ids[0] == p)[0]) for p in (1, 2))
    no_robot = (np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1, bool))
    apart = []
    for t in range(steps):
        if t == push_at:
            crowd.velocity_mps[0, two] += (0.0, 2.0)
        crowd.step(*no_robot)
        apart.append(np.linalg.norm(crowd.xy_m[0, one] - crowd.xy_m[0, two]))
    return np.array(apart)


def test_a_pushed_companion_is_pulled_back_to_the_group(tmp_path: Path) -> None:
    scene = _pair(tmp_path)
    free = _pushed(scene, CrowdConfig())
    kept = _pushed(scene, CrowdConfig(group_attraction_per_s2=2.0))
    # Before the push both walk about as recorded, with or without the attraction.
    assert np.all(np.abs(free[:5] - PAIR_M) < 0.1) and np.all(np.abs(kept[:5] - PAIR_M) < 0.1)
    # The push throws the member out by about as much either way.
    assert free[6] > PAIR_M + 0.4 and kept[6] > PAIR_M + 0.3
    # Without the attraction each walks on to their own goal: they stay apart for seconds.
    assert np.all(free[10:16] > PAIR_M + 0.3)
    # With it the pushed one comes back to their recorded spacing within about 3 s.
    assert np.all(kept[13:] < PAIR_M + 0.15)
    assert np.all(kept[10:16] < free[10:16] - 0.2)


def test_off_by_default_and_the_calibration_measures_the_groups(tmp_path: Path) -> None:
    assert CrowdConfig().group_attraction_per_s2 == 0.0
    with pytest.raises(Exception, match="finite numbers"):
        CrowdConfig(group_attraction_per_s2=-1.0)
    # The calibration's group figure: how far the companions' distance is from the recorded
    # one (here they walk as recorded, so it is small, and 0 pairs gives NaN).
    scene = _pair(tmp_path)
    c = calibrate(scene, CrowdConfig(), free=False)
    assert 0.0 <= c.group_spacing_error_m < 0.1
    rows = _walk(1, (0.0, 0.0), (0.5, 0.0), 10) + _walk(2, (0.0, 3.0), (0.5, 0.0), 10)
    alone = load_scene(write_scene(tmp_path / "alone", None, np.eye(3), rows))
    assert np.isnan(calibrate(alone, CrowdConfig(), free=False).group_spacing_error_m)


def test_crowd_calibrate_takes_the_group_attraction(tmp_path: Path, capsys) -> None:
    import json

    from deepmotion.cli.main import main

    _pair(tmp_path)
    folder = str(tmp_path / "pair")
    assert main(["crowd", "calibrate", folder, "--group-attraction", "2", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["crowd"]["group_attraction_per_s2"] == 2.0
    assert printed["scenes"][0]["group_spacing_error_m"] < 0.1
    assert main(["crowd", "calibrate", folder]) == 0
    assert "groups" in capsys.readouterr().out.splitlines()[0]
