"""The package's layers import only downwards (data <- simulator <- models <- training <-
evaluation <- report <- pipeline <- envs <- cli), read from the source, not by importing it."""

from __future__ import annotations

import ast
from pathlib import Path

import deepmotion

LAYERS = (
    "data",
    "simulator",
    "models",
    "training",
    "evaluation",
    "report",
    "pipeline",
    "envs",
    "cli",
)
# Modules outside the layered folders that any layer may use (they import nothing of ours
# above ``errors``), and their own rank: below every folder.
SHARED = {"errors", "io", "locking", "lazy", "__init__"}
ROOT = Path(deepmotion.__file__).parent


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every ``deepmotion.*`` import in a file, lazy ones included."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
    return [(line, m) for line, m in found if m == "deepmotion" or m.startswith("deepmotion.")]


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if len(parts) < 2:
        return None
    return LAYERS.index(parts[1]) if parts[1] in LAYERS else None


def upward_imports() -> list[str]:
    bad = []
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT)
        if rel.parts[0] not in LAYERS:
            continue
        own = LAYERS.index(rel.parts[0])
        for line, module in _imports(path):
            target = _layer(module)
            if target is not None and target > own:
                bad.append(
                    f"{rel}:{line} imports {module} ({LAYERS[target]} is above {rel.parts[0]})"
                )
    return bad


def test_no_layer_imports_one_above_it() -> None:
    assert upward_imports() == []


def test_the_check_sees_an_upward_import(tmp_path: Path, monkeypatch) -> None:
    fake = tmp_path / "deepmotion"
    (fake / "data").mkdir(parents=True)
    (fake / "data" / "bad.py").write_text("from deepmotion.training.train import train_run\n")
    (fake / "models").mkdir()
    (fake / "models" / "lazy.py").write_text(
        "def f():\n    from deepmotion.evaluation import runner\n"
    )
    monkeypatch.setattr(__import__(__name__, fromlist=["ROOT"]), "ROOT", fake)
    found = upward_imports()
    assert len(found) == 2 and "data/bad.py:1" in found[0] and "models/lazy.py:2" in found[1]


def test_shared_top_level_modules_import_no_layer() -> None:
    for name in SHARED - {"__init__"}:
        for _line, module in _imports(ROOT / f"{name}.py"):
            assert _layer(module) is None, (name, module)
