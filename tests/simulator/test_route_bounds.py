"""The route grid is bounded before it is allocated: a homography of 100 m per pixel (a
mistake for 0.1) gives one line naming the map and H.txt, not a grid of gigabytes."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from deepmotion import load_scene
from deepmotion.errors import DeepMotionError
from deepmotion.simulator.route import MAX_ROUTE_CELLS, MAX_ROUTE_PATH_CELLS, RouteMap
from tests.helpers import metric_homography, write_scene

SRC = str(Path(__file__).parents[2] / "src")


def _scene_at(tmp_path: Path, pixel_m: float) -> Path:
    occupied = np.zeros((60, 60), bool)
    occupied[20:30, 20:30] = True
    rows = [(10 * k, 1, pixel_m * (5 + k), pixel_m * 5) for k in range(10)]
    rows += [(10 * k, 2, pixel_m * 5, pixel_m * (5 + k)) for k in range(10)]
    return write_scene(tmp_path / "scene", occupied, metric_homography(pixel_m, 60), rows)


@pytest.mark.slow
def test_a_route_grid_past_the_cap_is_refused_in_one_line(tmp_path: Path) -> None:
    folder = _scene_at(tmp_path, 100.0)  # 6 km x 6 km: 900 million cells of 0.2 m
    prelude = textwrap.dedent(
        f"""
        import resource, sys
        sys.path.insert(0, {SRC!r})
        from deepmotion.cli.main import main
        cap = 3 * 2**30
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
        """
    )
    out = tmp_path / "out"
    code = prelude + (
        f"sys.exit(main(['evaluate', '--method', 'straight_line', '--data', {str(folder)!r}, "
        f"'--route', '--out', {str(out)!r}]))"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 1, run.stderr[-2000:]
    assert "Traceback" not in run.stderr and run.stderr.count("\n") == 1
    assert f"deepmotion: error: {folder / 'map.png'}: with the scale of {folder / 'H.txt'}" in (
        run.stderr
    )
    assert f"expected at most {MAX_ROUTE_CELLS:,} (MAX_ROUTE_CELLS)" in run.stderr
    assert "run without --route" in run.stderr
    assert not out.exists()


def test_routes_to_too_many_goals_are_refused(tmp_path: Path, monkeypatch) -> None:
    scene = load_scene(_scene_at(tmp_path, 0.1))
    goals = np.array([scene.track(p).goal_xy_m for p in scene.people])
    RouteMap(scene, goals)  # 6 m x 6 m: fine
    import deepmotion.simulator.route as route

    monkeypatch.setattr(route, "MAX_ROUTE_PATH_CELLS", 1000)
    with pytest.raises(DeepMotionError, match="routes to 2 goals over a grid of"):
        RouteMap(scene, goals)
    assert MAX_ROUTE_PATH_CELLS >= 250 * 26_245  # every test episode of seq_eth at once
