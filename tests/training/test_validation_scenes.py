"""With validation scenes in the split, both trainers choose on their people: every training
person trains, no test person is ever looked at, and the plus trainer's validation people are
a seeded share of ``validation_people`` of them."""

from __future__ import annotations

from pathlib import Path

import pytest

from deepmotion.data.scene import Scene, load_scene
from deepmotion.data.split import Split, cross_scene_split, split_people
from deepmotion.data.synthetic import SyntheticSceneConfig, write_synthetic_scene
from deepmotion.errors import DeepMotionError
from deepmotion.training.data import prepare_samples
from deepmotion.training.plus_train import PlusTrainConfig, _people


@pytest.fixture(scope="module")
def scenes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Scene]:
    root = tmp_path_factory.mktemp("val")
    config = SyntheticSceneConfig(n_people=12, duration_s=30.0)
    return {
        name: load_scene(write_synthetic_scene(root / name, seed=seed, config=config))
        for seed, name in enumerate(("train", "val", "test"), start=3)
    }


def _split(scenes: dict[str, Scene]) -> Split:
    return cross_scene_split([scenes["train"]], [scenes["test"]], validation_scenes=[scenes["val"]])


def test_the_plus_trainer_validates_on_the_validation_scenes(scenes: dict[str, Scene]) -> None:
    split = _split(scenes)
    train, val = _people(list(scenes.values()), split, PlusTrainConfig())
    assert train == {"train": scenes["train"].usable_people, "val": [], "test": []}
    assert val == {"train": [], "val": scenes["val"].usable_people, "test": []}
    # A seeded share when there are more than validation_people of them.
    _, few = _people(list(scenes.values()), split, PlusTrainConfig(validation_people=3))
    _, again = _people(list(scenes.values()), split, PlusTrainConfig(validation_people=3))
    assert few == again and len(few["val"]) == 3
    assert set(few["val"]) <= set(scenes["val"].usable_people)
    with pytest.raises(DeepMotionError, match="validation_people"):
        PlusTrainConfig(validation_people=0)


def test_without_validation_scenes_the_trainers_slice_the_training_people(
    scenes: dict[str, Scene],
) -> None:
    split = split_people([scenes["train"]], seed=0)
    assert split.validation == () and "validation" not in split.to_json()
    train, val = _people([scenes["train"]], split, PlusTrainConfig())
    assert set(train["train"]) | set(val["train"]) == {p for _, p in split.train}
    assert not set(train["train"]) & set(val["train"])


def test_the_paper_trainer_stops_early_on_the_validation_scenes(
    scenes: dict[str, Scene],
) -> None:
    split = _split(scenes)
    data = prepare_samples(
        list(scenes.values()),
        split,
        seed=0,
        validation_fraction=0.1,
        max_people=None,
        lidar_range_m=30.0,
    )
    sizes = data.sizes()
    assert sizes["validation_tracks"] == len(scenes["val"].usable_people)
    assert sizes["train_tracks"] == len(scenes["train"].usable_people)
    assert sizes["test_tracks"] == len(scenes["test"].usable_people)


def test_a_split_with_validation_reads_back_and_sides_must_be_disjoint(
    scenes: dict[str, Scene], tmp_path: Path
) -> None:
    split = _split(scenes)
    assert Split.load(split.save(tmp_path / "split.json")) == split
    with pytest.raises(DeepMotionError, match="both a training and a validation scene"):
        cross_scene_split([scenes["train"]], [scenes["test"]], validation_scenes=[scenes["train"]])
