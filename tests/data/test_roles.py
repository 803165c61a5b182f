"""Scene roles (``scenes.toml``): names and patterns, the stronger role wins, every loaded
scene needs a role, every pattern a scene; bad files are one clear error naming the file."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from deepmotion.data.roles import DEFAULT_ROLES_FILE, SceneRoles, roles_record
from deepmotion.errors import DeepMotionError


@dataclass
class Named:
    name: str


SCENES = [
    Named(n) for n in ("seq_eth", "zara01", "gates_video2", "hyang_video7", "edinburgh_01Aug")
]


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scenes.toml"
    path.write_text(text)
    return path


def test_patterns_give_each_scene_the_strongest_role(tmp_path: Path) -> None:
    roles = SceneRoles.load(
        _write(
            tmp_path,
            'train = ["*_video*", "edinburgh_*"]\n'
            'validation = ["hyang_video*", "edinburgh_01Aug"]\n'
            'test = ["seq_eth", "zara01"]\n',
        )
    )
    assigned = roles.assign(SCENES)
    assert [s.name for s in assigned["train"]] == ["gates_video2"]
    assert [s.name for s in assigned["validation"]] == ["hyang_video7", "edinburgh_01Aug"]
    assert [s.name for s in assigned["test"]] == ["seq_eth", "zara01"]
    record = roles_record(assigned, roles.source)
    assert record["scenes"]["hyang_video7"] == "validation"
    assert record["file"].endswith("scenes.toml")


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('train = ["a"]\ntest = ["b"]\nvalidaton = ["c"]\n', "unknown key(s) validaton"),
        ('train = "a"\ntest = ["b"]\n', "'train' must be a list"),
        ('train = ["a"]\n', "at least one 'train' and one 'test'"),
        ('train = [1]\ntest = ["b"]\n', "'train' must be a list of scene names"),
        ("train = [\n", "not valid TOML"),
    ],
)
def test_a_bad_roles_file_is_one_error_naming_it(tmp_path: Path, text: str, words: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(DeepMotionError, match=r"scenes\.toml") as err:
        SceneRoles.load(path)
    assert words in str(err.value)


def test_a_scene_without_a_role_or_a_name_without_a_scene_is_an_error(tmp_path: Path) -> None:
    roles = SceneRoles(train=("*_video*",), test=("seq_eth",), source="r.toml")
    with pytest.raises(DeepMotionError, match=r"no role for scene.*zara01"):
        roles.assign(SCENES)
    roles = SceneRoles(train=("*",), test=("seq_eth", "seq_hotel"), source="r.toml")
    with pytest.raises(DeepMotionError, match="no scene loaded is called 'seq_hotel'"):
        roles.assign(SCENES)
    # Everything matched by test: no training scene left.
    roles = SceneRoles(train=("*",), test=("*",), source="r.toml")
    with pytest.raises(DeepMotionError, match="no loaded scene has the role train"):
        roles.assign(SCENES)
    with pytest.raises(DeepMotionError, match="file not found"):
        SceneRoles.load(tmp_path / "missing.toml")


def test_the_packaged_default_names_the_four_test_scenes_and_validates_on_other_places() -> None:
    roles = SceneRoles.load(DEFAULT_ROLES_FILE)
    assert roles.test == ("seq_eth", "seq_hotel", "zara01", "students001")
    assert roles.role_of("hyang_video7") == "validation"
    assert roles.role_of("gates_video2") == "train"
    assert roles.role_of("edinburgh_01Jul") == "train"
    assert roles.role_of("edinburgh_01Aug") == "validation"
    assert roles.role_of("seq_eth") == "test"
