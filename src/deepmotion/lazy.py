"""Attributes of a package imported from their modules on first use (PEP 562), so that
importing the package (or any module under it, e.g. ``deepmotion.errors`` for the command
line) does not import numpy, scipy or torch."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable


def lazy_attributes(
    package: str, module_of: dict[str, str]
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package``: attribute ``name`` is
    ``module_of[name]``'s attribute of that name, imported when first asked for."""

    def getattr_(name: str) -> object:
        module = module_of.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module), name)

    def dir_() -> list[str]:
        return sorted(set(module_of) | set(vars(sys.modules[package])))

    return getattr_, dir_
