"""The train/test split of people, pooled over scenes, seeded, saved next to every run.

Only the usable people (``Scene.usable_people``: two or more annotated positions) are split;
the others have no step to learn or episode to run. The split is a JSON object ``{"seed",
"train_fraction", "train": [[scene, id], ...], "test": [[scene, id], ...]}``, with
``"validation": [[scene, id], ...]`` when the run has validation scenes.

Two kinds: :func:`split_people`, a seeded random share of the people pooled over the scenes
(the default protocol), and :func:`cross_scene_split`, all the people of some scenes against
all the people of others (the cross-scene protocols), with the people of validation scenes on
a side of their own when scene roles give some (:mod:`deepmotion.data.roles`). Without a
validation side, every trainer validates (early stop, best round) on a seeded slice of the
training people; with one, on the validation people. Test people are never used for a choice.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deepmotion.data.scene import Scene
from deepmotion.errors import DeepMotionError
from deepmotion.io import write_json

PersonKey = tuple[str, int]


@dataclass(frozen=True)
class Split:
    seed: int
    train_fraction: float
    train: tuple[PersonKey, ...]
    test: tuple[PersonKey, ...]
    # People of the validation scenes: every setting, early stop and best round is chosen on
    # them when there are any (else on a seeded slice of the training people).
    validation: tuple[PersonKey, ...] = ()

    def to_json(self) -> dict:
        obj = {
            "seed": self.seed,
            "train_fraction": self.train_fraction,
            "train": [list(k) for k in self.train],
            "test": [list(k) for k in self.test],
        }
        if self.validation:  # absent otherwise: a split without one reads and writes as before
            obj["validation"] = [list(k) for k in self.validation]
        return obj

    @classmethod
    def from_json(cls, obj: dict, *, source: str = "split") -> Split:
        """The split of a parsed split file, checked: an integer seed, a finite
        train_fraction in [0, 1], each side a list of ``[scene, person id]`` (a scene name, an
        integer id in [0, 2**31)), nobody twice on a side and nobody on both sides (a test
        person trained on would leak into the test figures). Errors name ``source``."""
        if (
            not isinstance(obj, dict)
            or not {"seed", "train_fraction", "train", "test"} <= obj.keys()
        ):
            raise DeepMotionError(
                "expected a split: a JSON object with seed, train_fraction, train and test",
                file=source,
            )
        seed, fraction = obj["seed"], obj["train_fraction"]
        if not _is_int(seed):
            raise DeepMotionError(f"expected the seed to be an integer, got {seed!r}", file=source)
        if not (_is_number(fraction) and math.isfinite(fraction) and 0 <= fraction <= 1):
            raise DeepMotionError(
                f"expected train_fraction to be a finite number in [0, 1], got {fraction!r}",
                file=source,
            )
        names = ("train", "test", "validation")
        sides = {side: _side(obj.get(side, []), side, source) for side in names}
        for first, second in (("train", "test"), ("train", "validation"), ("validation", "test")):
            at = {key: i for i, key in enumerate(sides[first])}
            for i, key in enumerate(sides[second]):
                if key in at:
                    raise DeepMotionError(
                        f"person {key[1]} of scene {key[0]!r} is on both sides ({first} entry "
                        f"{at[key] + 1}, {second} entry {i + 1}): a person chosen on or trained "
                        f"on leaks into the figures of the other side; expected disjoint "
                        "train, validation and test sides",
                        file=source,
                    )
        return cls(
            seed=int(seed),
            train_fraction=float(fraction),
            train=sides["train"],
            test=sides["test"],
            validation=sides["validation"],
        )

    def save(self, path: str | Path) -> Path:
        return write_json(path, self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> Split:
        try:
            obj = json.loads(Path(path).read_text())
        except (OSError, ValueError) as err:  # JSON and UTF-8 errors are ValueErrors
            raise DeepMotionError(f"cannot read the split ({err})", file=path) from None
        return cls.from_json(obj, source=str(path))

    def people(self, side: str, scene: str) -> list[int]:
        """Person ids of ``scene`` on ``side`` ("train", "validation" or "test")."""
        keys = {"train": self.train, "validation": self.validation, "test": self.test}[side]
        return [p for s, p in keys if s == scene]

    def test_subset(self, max_people: int | None, seed: int) -> dict[str, list[int]]:
        """The test people per scene, or a seeded random subset of ``max_people`` of them."""
        keys = list(self.test)
        if max_people is not None and len(keys) > max_people:
            order = np.random.default_rng(seed).permutation(len(keys))[:max_people]
            keys = sorted(keys[i] for i in order)
        out: dict[str, list[int]] = {}
        for scene, pid in keys:
            out.setdefault(scene, []).append(pid)
        return out


MAX_PERSON_ID = 2**31  # as in the scene files: person ids are integers in [0, 2**31)


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _side(entries: object, side: str, source: str) -> tuple[PersonKey, ...]:
    """The ``[scene, person id]`` entries of one side, checked (see :meth:`Split.from_json`)."""
    if not isinstance(entries, list):
        raise DeepMotionError(
            f"expected {side} to be a list of [scene, person id], got {type(entries).__name__}",
            file=source,
        )
    keys: list[PersonKey] = []
    first: dict[PersonKey, int] = {}
    for i, entry in enumerate(entries, start=1):
        where = f"{side} entry {i}"
        if not (isinstance(entry, list) and len(entry) == 2):
            raise DeepMotionError(
                f"{where}: expected [scene, person id], got {json.dumps(entry)[:60]}", file=source
            )
        scene, pid = entry
        if not isinstance(scene, str) or not scene:
            raise DeepMotionError(
                f"{where}: expected the scene to be a name (a string), got {scene!r}", file=source
            )
        if not (_is_int(pid) and 0 <= pid < MAX_PERSON_ID):
            raise DeepMotionError(
                f"{where}: expected the person id to be an integer in [0, 2**31), got {pid!r}",
                file=source,
            )
        key = (scene, int(pid))
        if key in first:
            raise DeepMotionError(
                f"{where}: person {pid} of scene {scene!r} is listed twice on the {side} side "
                f"(first as {side} entry {first[key]}); expected each person once",
                file=source,
            )
        first[key] = i
        keys.append(key)
    return tuple(keys)


def split_people(scenes: list[Scene], *, seed: int = 0, train_fraction: float = 2 / 3) -> Split:
    """A seeded random split of every usable person of ``scenes``, pooled."""
    keys = [(s.name, p) for s in scenes for p in s.usable_people]
    if len(keys) < 2:
        raise DeepMotionError("a split needs at least two people with two or more positions")
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(keys))
    n_train = int(round(train_fraction * len(keys)))
    n_train = min(max(n_train, 1), len(keys) - 1)
    train = sorted(keys[i] for i in order[:n_train])
    test = sorted(keys[i] for i in order[n_train:])
    return Split(seed=seed, train_fraction=train_fraction, train=tuple(train), test=tuple(test))


def cross_scene_split(
    train_scenes: list[Scene],
    test_scenes: list[Scene],
    *,
    seed: int = 0,
    validation_scenes: list[Scene] = (),  # type: ignore[assignment]
) -> Split:
    """Train on every usable person of ``train_scenes``, test on every usable person of
    ``test_scenes`` (the cross-scene protocols of ``reproduce``), and validate on every usable
    person of ``validation_scenes`` when given. ``seed`` is recorded (the split itself is not
    random); ``train_fraction`` is the share of people on the train side. A scene on two
    sides, or a side without people, is an error."""
    sides = {"training": train_scenes, "validation": validation_scenes, "test": test_scenes}
    seen: dict[str, str] = {}
    for side, scenes in sides.items():
        for scene in scenes:
            if scene.name in seen and seen[scene.name] != side:
                what = (
                    "both trained and tested on"
                    if {seen[scene.name], side} == {"training", "test"}
                    else f"both a {seen[scene.name]} and a {side} scene"
                )
                raise DeepMotionError(
                    f"scene {scene.name} is {what}; a cross-scene split needs disjoint "
                    "training, validation and test scenes"
                )
            seen[scene.name] = side
    keys = {
        side: sorted((s.name, p) for s in scenes for p in s.usable_people)
        for side, scenes in sides.items()
    }
    for side, scenes in sides.items():
        if not keys[side] and (scenes or side != "validation"):
            names = ", ".join(s.name for s in scenes) or "none"
            raise DeepMotionError(
                f"the {side} scenes ({names}) have no person with two or more positions"
            )
    train, test = keys["training"], keys["test"]
    fraction = len(train) / (len(train) + len(test))
    return Split(
        seed=seed,
        train_fraction=fraction,
        train=tuple(train),
        test=tuple(test),
        validation=tuple(keys["validation"]),
    )
