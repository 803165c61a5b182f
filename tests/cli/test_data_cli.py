from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from deepmotion.cli.main import main


def test_data_check_prints_statistics(synthetic_dir: Path, capsys) -> None:
    assert main(["data", "check", str(synthetic_dir), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["people"] >= 30 and rows[0]["on_obstacles"] == 0.0
    assert 0.8 < rows[0]["mean_speed_mps"] < 1.8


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
