"""The work a map makes is bounded, not only its pixels: a checkerboard (every obstacle pixel
a wall disc) is refused with its count and the cap, naming map.png."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from deepmotion import DeepMotionError, load_scene
from deepmotion.cli.main import main
from deepmotion.data.obstacles import MAX_WALL_DISCS, ObstacleMap, boundary_pixels
from tests.helpers import metric_homography, write_scene


def _checkerboard(side: int) -> np.ndarray:
    r = np.arange(side)
    return (r[:, None] + r[None, :]) % 2 == 1


def test_a_checkerboard_map_is_refused_with_its_wall_count(tmp_path: Path, capsys) -> None:
    side = 500  # 125,000 obstacle pixels, every one on a boundary
    folder = write_scene(
        tmp_path / "board", None, metric_homography(0.05, side), [(0, 1, 1.0, 1.0), (10, 1, 2, 2)]
    )
    Image.fromarray(_checkerboard(side).astype(np.uint8) * 255).save(folder / "map.png")
    with pytest.raises(DeepMotionError) as info:
        load_scene(folder)
    assert info.value.file == str(folder / "map.png")
    assert "the map has 125,000 boundary obstacle pixels" in str(info.value)
    assert f"expected at most {MAX_WALL_DISCS:,} (MAX_WALL_DISCS)" in str(info.value)
    assert main(["data", "check", str(folder)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "125,000 boundary obstacle pixels" in err


def test_an_obstacle_map_made_in_python_is_bounded_too() -> None:
    board = ObstacleMap(_checkerboard(500), np.eye(3), source="board.png")
    with pytest.raises(DeepMotionError, match=r"^board.png: the map has 125,000 boundary"):
        _ = board.boundary_discs


@pytest.mark.slow
def test_solid_obstacles_of_a_big_map_are_few_discs(tmp_path: Path) -> None:
    # a 4000 x 4000 map with a solid block: only its outline becomes discs
    occ = np.zeros((4000, 4000), bool)
    occ[1000:3000, 1000:3000] = True
    assert boundary_pixels(occ).sum() == 4 * 2000 - 4
    assert len(ObstacleMap(occ, np.eye(3)).boundary_discs) == 7996


def test_the_eth_maps_are_far_below_the_cap(seq_eth, seq_hotel) -> None:
    assert len(seq_eth.obstacle_map.boundary_discs) == 2273
    assert len(seq_hotel.obstacle_map.boundary_discs) == 472
    assert MAX_WALL_DISCS >= 40 * 2273
