from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from deepmotion.cli.main import main


def test_data_check_prints_statistics(synthetic_dir: Path, capsys) -> None:
    assert main(["data", "check", str(synthetic_dir), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["people"] >= 30 and rows[0]["on_obstacles"] == 0.0
    assert 0.8 < rows[0]["mean_speed_mps"] < 1.8


@pytest.mark.slow
def test_data_check_invalid_scene_exits_nonzero_without_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "H.txt").write_text("1 0 0\n0 1 0\n0 0 1\n")
    (bad / "obsmat.txt").write_text("1 2 3\n")
    proc = subprocess.run(
        [sys.executable, "-m", "deepmotion.cli.main", "data", "check", str(bad)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    assert "obsmat.txt, line 1: expected 8 numbers" in proc.stderr


def test_data_synthetic_writes_a_loadable_scene(tmp_path: Path, capsys) -> None:
    assert main(["data", "synthetic", "--out", str(tmp_path / "s")]) == 0
    assert main(["data", "check", str(tmp_path / "s")]) == 0
    assert "s" in capsys.readouterr().out
    # never overwrites an existing scene
    assert main(["data", "synthetic", "--out", str(tmp_path / "s")]) == 1


def test_no_data_anywhere_says_what_it_looked_for(tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.delenv("DEEPMOTION_DATA", raising=False)
    monkeypatch.setattr("deepmotion.data.paths.default_data_dir", lambda: tmp_path / "cache")
    assert main(["data", "check"]) == 1
    err = capsys.readouterr().err
    assert "DEEPMOTION_DATA" in err and "deepmotion data download" in err and "cache" in err


def test_data_check_prints_density_near_fraction_and_no_map(tmp_path: Path, capsys) -> None:
    from tests.helpers import write_four_column

    rows = [(0, 1, 1.0, 2.0), (10, 1, 1.5, 2.0), (20, 1, 2.0, 2.25), (40, 1, 3.0, 2.25)]
    rows += [(10, 2, 5.0, 1.0), (20, 2, 5.0, 1.4), (30, 2, 5.0, 1.9), (30, 3, 7.0, 7.0)]
    rows += [(20, 4, 2.9, 2.25), (30, 4, 3.5, 2.25)]  # 0.9 m from person 1 at frame 20
    path = write_four_column(tmp_path / "walk.txt", rows)
    assert main(["data", "check", str(path), "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["people"] == 4 and row["frames"] == 5 and row["duration_s"] == 1.6
    # present per frame: 1, 2, 3, 3, 1
    assert row["density_mean"] == 2.0 and row["density_max"] == 3
    assert row["near_fraction"] == 0.5  # persons 1 and 4
    assert row["has_map"] is False and row["on_obstacles"] is None
    assert main(["data", "check", str(path)]) == 0
    header, line = capsys.readouterr().out.splitlines()
    assert "density mean/max" in header and "within 1 m" in header
    assert line.split()[0] == "walk" and line.endswith("no map")
    assert "2.0 / 3" in line and "50.0%" in line


def test_data_check_of_a_scene_with_a_map_prints_its_obstacle_fraction(
    synthetic_dir: Path, capsys
) -> None:
    assert main(["data", "check", str(synthetic_dir)]) == 0
    line = capsys.readouterr().out.splitlines()[1]
    assert line.endswith("0.00%") and "no map" not in line


@pytest.mark.realdata
def test_data_check_of_the_four_scenes(ewap_root: Path, ucy_root: Path, capsys) -> None:
    assert main(["data", "check", str(ewap_root), str(ucy_root), "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert list(rows) == ["seq_eth", "seq_hotel", "students001", "zara01"]
    assert [rows[n]["people"] for n in rows] == [360, 390, 415, 148]
    assert rows["seq_eth"]["has_map"] and rows["seq_hotel"]["has_map"]
    assert rows["zara01"]["on_obstacles"] is None and rows["students001"]["on_obstacles"] is None
    # students001 is far denser than the others, and nearly everybody meets somebody there.
    assert rows["students001"]["density_mean"] > 5 * rows["seq_eth"]["density_mean"]
    assert rows["students001"]["near_fraction"] > 0.9
