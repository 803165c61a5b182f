"""Policies for the rows of a results table: trained networks from their checkpoints, and a
user's own policy class (``--policy package.module:Class`` or ``path/to/file.py:Class``)."""

from __future__ import annotations

import importlib
import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType

from deepmotion.errors import DeepMotionError
from deepmotion.simulator.policy import Policy

POLICY_SPEC = "package.module:Class or path/to/file.py:Class"


def network_policy(
    checkpoint: str | Path,
    name: str | None = None,
    notes: dict | None = None,
    *,
    detour: bool = True,
    decision: dict | None = None,
    runtime: str = "torch",
) -> Policy:
    """The checkpoint's network as a policy (``load_policy``), named ``name`` (default: its
    method); ``detour``, ``decision`` and ``runtime`` as for ``load_policy``
    (``deepmotion_plus`` goes round walls; its decision settings changed; ONNX Runtime).

    With the torch runtime, if the fast inference path (folded batch norm) cannot be built for this model, the network
    runs as trained instead (same outputs, slower); ``notes["inference"]`` records which.
    """
    from deepmotion.models.checkpoint import load_policy

    if runtime != "torch":
        policy = load_policy(
            checkpoint, name=name, detour=detour, decision=decision, runtime=runtime
        )
        if notes is not None:
            notes["inference"] = runtime
        return policy
    try:
        policy = load_policy(checkpoint, name=name, detour=detour, decision=decision)
        mode = "fast"
    except (RuntimeError, ValueError) as err:
        policy = load_policy(checkpoint, name=name, detour=detour, decision=decision, fast=False)
        mode = f"plain (fast inference failed: {err})"
    if notes is not None:
        notes["inference"] = mode
    return policy


def _first_line(err: BaseException) -> str:
    """``Type: message`` of an exception raised by a user's code, on one line."""
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def _import_target(target: str, spec: str) -> ModuleType:
    """The module of ``--policy``'s ``target``: a ``.py`` file (loaded under a name of its
    own, so that two files of the same name do not collide) or an importable module."""
    if target.endswith(".py"):
        path = Path(target)
        if not path.is_file():
            raise DeepMotionError(f"--policy {spec}: no such Python file", file=path)
        name = "deepmotion_user_policy_" + re.sub(r"\W", "_", str(path.resolve()))
        module_spec = importlib.util.spec_from_file_location(name, path)
        if module_spec is None or module_spec.loader is None:
            raise DeepMotionError(f"--policy {spec}: cannot load it as Python", file=path)
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[name] = module  # dataclasses and pickling look their module up here
        try:
            module_spec.loader.exec_module(module)
        except Exception as err:  # the user's code: any error, said on one line
            del sys.modules[name]
            raise DeepMotionError(
                f"--policy {spec}: importing the file failed ({_first_line(err)})", file=path
            ) from None
        return module
    try:
        return importlib.import_module(target)
    except ModuleNotFoundError as err:
        raise DeepMotionError(
            f"--policy {spec}: no module named {err.name or target!r}; expected {POLICY_SPEC} "
            "(a module must be importable: installed, or its folder on PYTHONPATH)"
        ) from None
    except Exception as err:  # the user's code: any error, said on one line
        raise DeepMotionError(
            f"--policy {spec}: importing {target} failed ({_first_line(err)})"
        ) from None


def load_user_policy(spec: str) -> Policy:
    """The policy named by ``spec``, ``package.module:Class`` or ``path/to/file.py:Class``:
    ``Class`` (any callable: a class or a factory function) is called with no arguments and
    must return a :class:`~deepmotion.simulator.policy.Policy` (``name``, ``reset``, ``act``;
    see that protocol). Every failure is one DeepMotionError saying what was expected."""
    target, _, attr = spec.rpartition(":")
    if not target or not attr or not all(part.isidentifier() for part in attr.split(".")):
        raise DeepMotionError(f"--policy takes {POLICY_SPEC}, got {spec!r}")
    module = _import_target(target, spec)
    obj: object = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            names = sorted(n for n in vars(module) if not n.startswith("_"))
            raise DeepMotionError(
                f"--policy {spec}: {target} has no {attr!r} (it defines "
                f"{', '.join(names[:8]) or 'nothing'}{', ...' if len(names) > 8 else ''})"
            )
        obj = getattr(obj, part)
    if not callable(obj):
        raise DeepMotionError(
            f"--policy {spec}: {attr} is a {type(obj).__name__}; expected a class (or a "
            "function) that makes the policy when called with no arguments"
        )
    try:
        policy = obj()
    except Exception as err:  # the user's code: any error, said on one line
        raise DeepMotionError(
            f"--policy {spec}: {attr}() failed ({_first_line(err)}); expected it to make the "
            "policy when called with no arguments"
        ) from None
    missing = [
        what
        for what, ok in (
            ("name (a str)", isinstance(getattr(policy, "name", None), str)),
            ("reset(n_episodes)", callable(getattr(policy, "reset", None))),
            ("act(observation) -> Action", callable(getattr(policy, "act", None))),
        )
        if not ok
    ]
    if missing:
        raise DeepMotionError(
            f"--policy {spec}: {attr}() made a {type(policy).__name__} without "
            f"{', '.join(missing)}; expected a deepmotion.simulator.policy.Policy"
        )
    return policy
