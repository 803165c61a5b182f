"""A split file is checked when it is read: no person on both sides (leakage), ids integers,
no person twice, a finite train_fraction in [0, 1]; each problem one error naming the file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deepmotion.cli.main import main
from deepmotion.data.split import Split
from deepmotion.errors import DeepMotionError

GOOD = {
    "seed": 0,
    "train_fraction": 0.5,
    "train": [["synthetic", 1], ["synthetic", 2]],
    "test": [["synthetic", 3], ["synthetic", 4]],
}


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "split.json"
    path.write_text(text)
    return path


def _with(**changes: object) -> str:
    return json.dumps({**GOOD, **changes})


BAD = {
    "overlap": (_with(test=[["synthetic", 3], ["synthetic", 2]]), "both sides"),
    "fractional id": (_with(train=[["synthetic", 1], ["synthetic", 1.5]]), "1.5"),
    "duplicate id": (_with(train=[["synthetic", 1], ["synthetic", 2], ["synthetic", 1]]), "twice"),
    "nan fraction": (
        json.dumps(GOOD).replace('"train_fraction": 0.5', '"train_fraction": NaN'),
        "train_fraction",
    ),
    "fraction above 1": (_with(train_fraction=1.5), "train_fraction"),
    "id a string": (_with(test=[["synthetic", "3"]]), "integer"),
    "id a bool": (_with(test=[["synthetic", True]]), "integer"),
    "negative id": (_with(test=[["synthetic", -3]]), "integer"),
    "scene a number": (_with(test=[[7, 3]]), "scene"),
    "seed a float": (_with(seed=1.5), "seed"),
    "entry of three": (_with(test=[["synthetic", 3, 4]]), "[scene, person id]"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_split_file_is_one_error_naming_the_file(tmp_path: Path, case: str) -> None:
    text, words = BAD[case]
    path = _write(tmp_path, text)
    with pytest.raises(DeepMotionError) as err:
        Split.load(path)
    assert err.value.file == str(path)
    assert "\n" not in str(err.value) and words in str(err.value), str(err.value)


def test_a_good_split_file_loads_and_round_trips(tmp_path: Path) -> None:
    split = Split.load(_write(tmp_path, json.dumps(GOOD)))
    assert split.train == (("synthetic", 1), ("synthetic", 2))
    split.save(tmp_path / "again.json")
    assert Split.load(tmp_path / "again.json") == split


@pytest.mark.slow
def test_train_refuses_a_split_that_leaks_test_people_into_training(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    path = _write(tmp_path, BAD["overlap"][0])
    out = tmp_path / "run"
    argv = ["train", "--method", "emp", "--data", str(synthetic_dir), "--split", str(path)]
    argv += ["--epochs", "1"]
    assert main([*argv, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and "both sides" in err, err
    assert not out.exists()  # nothing trained, nothing saved


def test_a_validation_person_on_the_train_or_test_side_is_refused(tmp_path: Path) -> None:
    base = {"seed": 0, "train_fraction": 0.5, "train": [["a", 1]], "test": [["b", 2]]}
    ok = tmp_path / "ok.json"
    ok.write_text(json.dumps({**base, "validation": [["c", 3]]}))
    assert Split.load(ok).validation == (("c", 3),)
    for side, key in (("train", ["a", 1]), ("test", ["b", 2])):
        path = tmp_path / f"{side}.json"
        path.write_text(json.dumps({**base, "validation": [key]}))
        with pytest.raises(DeepMotionError, match="both sides") as err:
            Split.load(path)
        assert "validation entry 1" in str(err.value) and str(path) in str(err.value)
