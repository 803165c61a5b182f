"""Numbers in scene files: one strict syntax, integral ids that fit, sane positions and speeds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deepmotion import DeepMotionError, load_scene
from deepmotion.cli.main import main
from tests.data.test_scene import _replace_line, _tiny


def _error(folder: Path) -> DeepMotionError:
    with pytest.raises(DeepMotionError) as info:
        load_scene(folder)
    assert "\n" not in str(info.value)
    return info.value


@pytest.mark.parametrize("value", ["1e308", "9.3e18", "1e30", "2147483648", "-1", "6.5"])
@pytest.mark.parametrize("column", ["frame", "id"])
def test_frame_and_person_ids_must_be_integers_that_fit(
    tmp_path: Path, value: str, column: str
) -> None:
    folder = _tiny(tmp_path / "s")
    row = f"{value} 1 1.5 0 1.0 0 0 0" if column == "frame" else f"6 {value} 1.5 0 1.0 0 0 0"
    _replace_line(folder / "obsmat.txt", 2, row)
    err = _error(folder)
    assert err.file == str(folder / "obsmat.txt") and err.line == 2
    assert "integer in [0, 2**31)" in str(err)
    assert ("frame number" if column == "frame" else "person id") in str(err)


def test_data_check_of_a_huge_frame_number_is_an_error_not_a_negative_duration(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    folder = _tiny(tmp_path / "s")
    _replace_line(folder / "obsmat.txt", 3, "9.3e18 1 2.0 0 1.2 0 0 0")
    assert main(["data", "check", str(folder)]) == 1
    captured = capsys.readouterr()
    assert "obsmat.txt, line 3" in captured.err and captured.out == ""


@pytest.mark.parametrize(
    ("row", "words"),
    [
        ("6 1 1.5 0 1.0 1e308 0 0", "v_x 1e+308 m/s is out of range"),
        ("6 1 1.5 0 1.0 0 0 -250", "v_y -250 m/s is out of range"),
        ("6 1 2e5 0 1.0 0 0 0", "pos_x 200000 m is out of range"),
        ("6 1 1.5 0 -1e300 0 0 0", "pos_y -1e+300 m is out of range"),
    ],
)
def test_positions_and_velocities_must_be_sane(tmp_path: Path, row: str, words: str) -> None:
    folder = _tiny(tmp_path / "s")
    _replace_line(folder / "obsmat.txt", 2, row)
    err = _error(folder)
    assert err.line == 2 and words in str(err), str(err)


@pytest.mark.parametrize("token", ["1_0", "0x10", "１０", "٣", "1e5_0", "1.0f", "--1"])
@pytest.mark.parametrize(
    ("name", "line", "template"),
    [
        ("obsmat.txt", 2, "6 1 1.5 0 {} 0 0 0"),
        ("H.txt", 1, "{} 0.1 0"),
        ("destinations.txt", 1, "{} 1.0"),
        ("groups.txt", 1, "1 {}"),
    ],
)
def test_only_plain_decimal_numbers_are_read(
    tmp_path: Path, token: str, name: str, line: int, template: str
) -> None:
    folder = _tiny(tmp_path / "s")
    if name in ("destinations.txt", "groups.txt"):
        (folder / name).write_text("3.0 1.0\n" if name == "destinations.txt" else "1 2\n")
    _replace_line(folder / name, line, template.format(token))
    err = _error(folder)
    assert err.file == str(folder / name) and err.line == line, str(err)
    assert "no underscores, hex, nan or inf" in str(err), str(err)


@pytest.mark.parametrize("token", ["nan", "-inf", "Infinity", "1e400"])
def test_non_finite_numbers_are_refused_in_every_file(tmp_path: Path, token: str) -> None:
    folder = _tiny(tmp_path / "s")
    (folder / "destinations.txt").write_text(f"3.0 1.0\n{token} 2.0\n")
    err = _error(folder)
    assert err.file == str(folder / "destinations.txt") and err.line == 2 and "finite" in str(err)


def test_group_ids_must_fit(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    (folder / "groups.txt").write_text("1 2\n1 9.3e18\n")
    err = _error(folder)
    assert err.file == str(folder / "groups.txt") and err.line == 2 and "2**31" in str(err)


def test_every_plain_spelling_still_loads(tmp_path: Path) -> None:
    folder = _tiny(tmp_path / "s")
    _replace_line(folder / "obsmat.txt", 2, "6.0 +1 1.5e+00 0 .1e1 0. -0 0,")
    (folder / "destinations.txt").write_text("  -2.0000000e+01   5.8566027e+00\n+3,1.\n")
    (folder / "groups.txt").write_text(" 1 2\n")
    scene = load_scene(folder)
    np.testing.assert_allclose(scene.track(1).xy_m[1], [1.5, 1.0])
    np.testing.assert_allclose(scene.destinations_m, [[-20.0, 5.8566027], [3.0, 1.0]])
    assert scene.groups == ((1, 2),)
