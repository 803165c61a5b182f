"""Commands a newcomer types from the docs: ``evaluate --method`` with a network's key says
where networks go, ``render`` without ``--scene`` picks the scene holding the person."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deepmotion.cli.main import main
from deepmotion.data.synthetic import write_synthetic_scene
from tests.helpers import metric_homography, write_scene


def test_evaluate_with_a_network_key_points_at_the_checkpoint(
    synthetic_dir: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "ev"
    assert (
        main(["evaluate", "--method", "grp", "--data", str(synthetic_dir), "--out", str(out)]) == 1
    )
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "non-learned" in err and "--checkpoint" in err and "grp/best.pt" in err
    assert not out.exists()
    assert (
        main(["evaluate", "--method", "nope", "--data", str(synthetic_dir), "--out", str(out)]) == 1
    )
    assert "dwa, sfm" in capsys.readouterr().err


@pytest.fixture(scope="module")
def two_scenes(synthetic_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder of scenes: the synthetic one, a copy under another name (same ids) and a tiny
    scene holding only person 999."""
    root = tmp_path_factory.mktemp("scenes")
    write_synthetic_scene(root / "a_synthetic", seed=0)
    write_synthetic_scene(root / "b_synthetic", seed=1)
    rows = [(0, 999, 1.0, 1.0), (10, 999, 1.5, 1.0), (20, 999, 2.0, 1.0)]
    write_scene(root / "tiny", np.zeros((20, 20), dtype=bool), metric_homography(0.25, 20), rows)
    return root


@pytest.mark.slow
def test_render_picks_the_scene_holding_the_person(
    two_scenes: Path, tmp_path: Path, capsys
) -> None:
    base = ["render", "--method", "straight_line", "--data", str(two_scenes), "--max-steps", "3"]
    assert main([*base, "--person", "999", "--out", str(tmp_path / "a.gif")]) == 0
    captured = capsys.readouterr()
    assert "on tiny person 999" in captured.out and captured.err == ""
    # In both synthetic scenes: the first by name, and said so.
    assert main([*base, "--person", "1", "--out", str(tmp_path / "b.gif")]) == 0
    captured = capsys.readouterr()
    assert "on a_synthetic person 1" in captured.out
    assert "a_synthetic, b_synthetic" in captured.err and "--scene" in captured.err
    # --scene still chooses.
    argv = [*base, "--person", "1", "--scene", "b_synthetic", "--out", str(tmp_path / "c.gif")]
    assert main(argv) == 0
    assert "on b_synthetic person 1" in capsys.readouterr().out
    # Nobody of that id anywhere: one line, no file.
    assert main([*base, "--person", "4242", "--out", str(tmp_path / "d.gif")]) == 1
    assert "--scene" in capsys.readouterr().err and not (tmp_path / "d.gif").exists()
