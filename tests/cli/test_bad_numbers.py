"""Numeric options that make no sense (NaN, inf, overflowing, zero counts) are one error, not a
numpy warning, a traceback or a silent NaN."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from deepmotion.cli.main import main


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--method", "sfm", "--lidar-range", "1e300"],
        ["evaluate", "--method", "sfm", "--lidar-range", "nan"],
        ["train", "--method", "emp", "--epochs", "1", "--sigma", "nan"],
        ["train", "--method", "emp", "--epochs", "1", "--sigma", "inf"],
        ["render", "--method", "sfm", "--person", "1", "--fps", "nan"],
        ["bench", "lidar", "--repeats", "0"],
        ["bench", "lidar", "--batch", "0"],
        ["bench", "networks", "--repeats", "0", "--methods", "emp"],
    ],
    ids=lambda a: "-".join(a[:1] + a[-2:]),
)
def test_a_nonsensical_number_is_one_error(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture, argv: list[str]
) -> None:
    if argv[:2] != ["bench", "networks"]:
        argv = [*argv, "--data", str(synthetic_dir)]
    if argv[0] in ("evaluate", "train"):
        argv = [*argv, "--out", str(tmp_path / "out")]
    if argv[0] == "render":
        argv = [*argv, "--out", str(tmp_path / "x.gif")]
    with warnings.catch_warnings():
        warnings.simplefilter("always")  # any numpy warning would be printed as a line too
        assert main(argv) == 1
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("deepmotion: error: "), lines
    assert not (tmp_path / "out").exists() and not (tmp_path / "x.gif").exists()


def test_the_cli_prints_foreign_warnings_as_one_line(
    capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    def noisy(args) -> int:
        warnings.warn("something\nspread over lines", RuntimeWarning, stacklevel=1)
        return 0

    monkeypatch.setattr("deepmotion.cli.data_cmd.run_check", noisy)  # registered at main()
    assert main(["data", "check"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("deepmotion: warning: RuntimeWarning: something spread over lines")
