"""Scene roles: which scenes train, which validate, which are tested.

A run on many scenes declares each scene's role in a small TOML file (``scenes.toml``)::

    # Every setting, early stop and best round is chosen on the validation scenes;
    # the test scenes are only ever evaluated.
    train = ["*_video*", "edinburgh_01Jul"]
    validation = ["hyang_video*", "edinburgh_01Aug"]
    test = ["seq_eth", "seq_hotel", "zara01", "students001"]

Each role lists scene names (the name a scene loads with: its folder's name, its file's stem,
``SCENE_videoN`` for a Stanford Drone video, ``edinburgh_DAY`` for an Edinburgh day) or
shell-style patterns (``*``, ``?``, ``[...]``). A scene that two roles match takes the
stronger one, test over validation over train, so that "every SDD video but one place" is two
short lines; every loaded scene must have a role (a loaded scene no role names is an error:
leave it out of ``--data`` or give it one). The package ships a default
(:data:`DEFAULT_ROLES_FILE`) for the ETH, UCY, SDD and Edinburgh scenes.
"""

from __future__ import annotations

import fnmatch
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from deepmotion.errors import DeepMotionError

ROLES = ("train", "validation", "test")
# Which role a scene matched by several takes: the later one of ROLES.
DEFAULT_ROLES_FILE = Path(__file__).with_name("scenes.toml")

_Named = TypeVar("_Named")


@dataclass(frozen=True)
class SceneRoles:
    """The scene-name patterns of each role (see the module docstring); ``source`` is the file
    they were read from."""

    train: tuple[str, ...]
    validation: tuple[str, ...] = ()
    test: tuple[str, ...] = ()
    source: str = "scene roles"

    def __post_init__(self) -> None:
        for role in ROLES:
            patterns = getattr(self, role)
            if not isinstance(patterns, tuple) or not all(
                isinstance(p, str) and p.strip() for p in patterns
            ):
                raise DeepMotionError(
                    f"'{role}' must be a list of scene names or patterns (strings)",
                    file=self.source,
                )
        if not self.train or not self.test:
            raise DeepMotionError(
                "expected at least one 'train' and one 'test' scene (name or pattern)",
                file=self.source,
            )

    @classmethod
    def load(cls, path: str | Path) -> SceneRoles:
        """Read a ``scenes.toml`` (keys ``train``, ``validation``, ``test``: lists of names)."""
        path = Path(path)
        try:
            obj = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise DeepMotionError(
                "file not found; expected a scenes.toml with train, validation and test lists",
                file=path,
            ) from None
        except (OSError, UnicodeDecodeError) as err:
            raise DeepMotionError(f"cannot read the scene roles ({err})", file=path) from None
        except tomllib.TOMLDecodeError as err:
            raise DeepMotionError(f"not valid TOML ({err})", file=path) from None
        unknown = sorted(set(obj) - set(ROLES))
        if unknown:
            raise DeepMotionError(
                f"unknown key(s) {', '.join(unknown)}; expected only {', '.join(ROLES)}",
                file=path,
            )
        values = {}
        for role in ROLES:
            value = obj.get(role, [])
            if not isinstance(value, list):
                raise DeepMotionError(
                    f"'{role}' must be a list of scene names, got {type(value).__name__}",
                    file=path,
                )
            values[role] = tuple(value)
        return cls(**values, source=str(path))

    def role_of(self, name: str) -> str | None:
        """The role of the scene called ``name`` (the strongest role that matches it), or None."""
        found = None
        for role in ROLES:
            if any(fnmatch.fnmatchcase(name, p) for p in getattr(self, role)):
                found = role
        return found

    def assign(self, scenes: Sequence[_Named]) -> dict[str, list[_Named]]:
        """The scenes (objects with a ``name``) of each role, in the given order; a scene
        without a role, a role without a scene (validation may be empty) and a pattern that
        matches nothing are errors naming them."""
        out: dict[str, list[_Named]] = {role: [] for role in ROLES}
        missing = []
        for scene in scenes:
            role = self.role_of(scene.name)  # type: ignore[attr-defined]
            if role is None:
                missing.append(scene.name)  # type: ignore[attr-defined]
            else:
                out[role].append(scene)
        if missing:
            raise DeepMotionError(
                f"no role for scene(s) {', '.join(missing)}; name them under train, validation "
                "or test, or leave them out of --data",
                file=self.source,
            )
        names = [s.name for s in scenes]  # type: ignore[attr-defined]
        unused = [
            p
            for role in ROLES
            for p in getattr(self, role)
            if not any(fnmatch.fnmatchcase(n, p) for n in names)
        ]
        if unused:
            raise DeepMotionError(
                f"no scene loaded is called {', '.join(repr(p) for p in unused)}; the scenes "
                f"are {', '.join(names)} (is a --data folder missing?)",
                file=self.source,
            )
        for role in ("train", "test"):
            if not out[role]:
                raise DeepMotionError(
                    f"no loaded scene has the role {role} (a stronger role took them all)",
                    file=self.source,
                )
        return out


def roles_record(assigned: dict[str, list], source: str) -> dict:
    """What results.json records of the roles: each scene's role and the file they came from."""
    return {
        "file": source,
        "scenes": {s.name: role for role in ROLES for s in assigned.get(role, [])},
    }
