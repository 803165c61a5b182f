"""A scene whose people all walk on one straight line (a box of zero height or width) gets a
whole report: the map raster and the viewer's box are widened to 1 m, not empty."""

from __future__ import annotations

import base64
import io
from pathlib import Path

import pytest
from PIL import Image

from deepmotion import load_scene
from deepmotion.cli.main import main
from deepmotion.report.html_data import MIN_EXTENT_M, map_data

ALONG_X = "0 1 0 0\n10 1 1 0\n20 1 2 0\n0 2 2 0\n10 2 1 0\n20 2 0 0\n"  # the reporter's
ALONG_Y = "0 1 3 0\n10 1 3 1\n20 1 3 2\n0 2 3 2\n10 2 3 1\n20 2 3 0\n"


@pytest.mark.parametrize("rows", [ALONG_X, ALONG_Y])
def test_the_map_of_people_on_one_line_is_a_real_image(tmp_path: Path, rows: str) -> None:
    path = tmp_path / "line.txt"
    path.write_text(rows)
    m = map_data(load_scene(path))
    assert m["x1"] - m["x0"] >= MIN_EXTENT_M - 0.01 and m["y1"] - m["y0"] >= MIN_EXTENT_M - 0.01
    png = base64.b64decode(m["png"].split(",", 1)[1])
    with Image.open(io.BytesIO(png)) as image:
        assert image.size[0] >= 1 and image.size[1] >= 1


@pytest.mark.parametrize("figures", [True, False])
@pytest.mark.parametrize("rows", [ALONG_X, ALONG_Y])
@pytest.mark.slow
def test_evaluate_writes_the_report_of_people_on_one_line(
    tmp_path: Path, capsys, rows: str, figures: bool
) -> None:
    path = tmp_path / "line.txt"
    path.write_text(rows)
    out = tmp_path / "out"
    argv = ["evaluate", "--method", "straight_line", "--data", str(path), "--out", str(out)]
    assert main(argv + ([] if figures else ["--no-figures"])) == 0, capsys.readouterr().err
    assert (out / "report.html").is_file() and (out / "results.json").is_file()
    assert (out / "figures" / "paths.png").is_file() == figures
