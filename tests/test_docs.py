"""The newcomer's path through the README and docs: they stand alone (no SPEC), say how to run
``deepmotion`` from the venv, their commands connect, their measured figures agree, and the
repository has what its metadata promises (LICENSE, .gitignore of the demo's output)."""

from __future__ import annotations

import argparse
import re
import tomllib
from pathlib import Path

from deepmotion.cli.main import build_parser
from deepmotion.evaluation.results import format_table

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"```[^\n]*\n(.*?)```", re.S)


def code_blocks(path: Path) -> list[str]:
    return FENCE.findall(path.read_text())


def commands(path: Path) -> list[str]:
    """Every ``deepmotion ...`` command line of the file's code blocks (continuations joined)."""
    out = []
    for block in code_blocks(path):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.strip()
            if re.match(r"(\.venv/bin/)?deepmotion ", line):
                out.append(line.split("#")[0].strip())
    return out


def test_the_docs_never_refer_to_a_spec_outside_the_repository() -> None:
    files = [*DOCS, *(ROOT / "src").rglob("*.py"), *(ROOT / "examples").rglob("*.py")]
    hits = [f"{f.relative_to(ROOT)}" for f in files if re.search(r"\bSPEC\b", f.read_text())]
    assert hits == []


def test_the_readme_says_how_to_run_deepmotion_right_after_the_set_up() -> None:
    text = (ROOT / "README.md").read_text()
    first_end = text.index("```", text.index("```") + 3)
    next_block = text.index("```", first_end + 3)
    assert "source .venv/bin/activate" in text[first_end:next_block]
    # The set-up itself calls the venv's programs by path (nothing is activated yet).
    setup = code_blocks(ROOT / "README.md")[0]
    assert re.findall(r"(?<![/\w])(deepmotion|python) ", setup) == [], setup
    for doc in DOCS[1:]:
        if commands(doc):
            assert "source .venv/bin/activate" in doc.read_text(), doc.name


def _outputs() -> tuple[set[str], set[str], set[str]]:
    """The ``--out`` folders of documented ``train`` commands, of ``reproduce`` / ``demo`` and
    of ``sweep``."""
    trained, reproduced, swept = set(), set(), set()
    for doc in DOCS:
        for cmd in commands(doc):
            out = re.search(r"--out (\S+)", cmd)
            if not out:
                continue
            if " train " in f" {cmd} ":
                trained.add(out.group(1).rstrip("/"))
            elif re.search(r"\b(reproduce|demo)\b", cmd):
                reproduced.add(out.group(1).rstrip("/"))
            elif re.search(r"\bsweep\b", cmd):
                swept.add(out.group(1).rstrip("/"))
    return trained, reproduced, swept


def _swept(folder: str, swept: set[str]) -> bool:
    """A sweep's cell run folder: SWEEP/cells/METHOD/seedS/FOLD/run."""
    parts = Path(folder).parts
    return (
        len(parts) >= 6
        and parts[-1] == "run"
        and parts[-5] == "cells"
        and parts[-3].startswith("seed")
        and str(Path(*parts[:-5])) in swept
    )


def test_every_documented_checkpoint_is_made_by_a_documented_command() -> None:
    trained, reproduced, swept = _outputs()
    assert trained and reproduced and swept
    found = 0
    for doc in DOCS:
        for cmd in commands(doc):
            for ckpt in re.findall(r"--checkpoint (\S+)", cmd):
                if ckpt in ("CKPT",):
                    continue
                found += 1
                folder = str(Path(ckpt).parent)
                made = (
                    folder in trained
                    or (
                        Path(folder).parent.name == "runs"
                        and str(Path(folder).parents[1]) in reproduced
                    )
                    or _swept(folder, swept)
                )
                assert made, f"{doc.name}: {ckpt} is made by no documented command"
    assert found >= 3


def _measured_rows() -> dict[str, set[tuple[str, str]]]:
    """(SPD, DTW) of each method row of every measured ETH table outside code blocks: the
    tables whose first column is headed ``method`` (cross-scene and ablation tables name their
    protocol or variant there instead), in the replayed crowd (the reactive crowd's tables have
    the disturbance columns, "people near")."""
    rows: dict[str, set[tuple[str, str]]] = {}
    for doc in DOCS:
        text = FENCE.sub("", doc.read_text())
        header = None
        for line in text.splitlines():
            if not line.startswith("|"):
                header = None
                continue
            cells = [c.strip() for c in line.strip("|").split("|")]
            if header is None:
                header = cells
                continue
            if header[0] != "method" or "SPD (m²)" not in header or "DTW (m)" not in header:
                continue
            if any("people near" in h for h in header):  # the reactive crowd's tables
                continue
            key = re.fullmatch(r"`([a-z_]+)`( \(.*\))?", cells[0])
            if key:
                spd = cells[header.index("SPD (m²)")].split(" [")[0].strip("*")
                dtw = cells[header.index("DTW (m)")].split(" [")[0].strip("*")
                rows.setdefault(key.group(1), set()).add((spd, dtw))
    return rows


def test_measured_figures_agree_across_the_docs() -> None:
    rows = _measured_rows()
    assert {"deepmotion_lstm", "straight_line", "sfm"} <= set(rows)
    disagree = {k: v for k, v in rows.items() if len(v) > 1}
    assert disagree == {}


def test_the_readme_shows_what_the_demo_prints() -> None:
    text = (ROOT / "README.md").read_text()
    demo = next(b for b in code_blocks(ROOT / "README.md") if "Finished in" in b)
    assert format_table({"methods": {}}).splitlines()[0] in demo  # the table's current shape
    for name in ("report.html", "results.md, results.json", "figures/paths.png", "runs/METHOD/"):
        assert name in demo
    assert "deepmotion demo" in text[: text.index(demo)]


def test_license_and_gitignore() -> None:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["license"] == {"text": "MIT"}
    licence = (ROOT / "LICENSE").read_text()
    assert (
        licence.startswith("MIT License") and "Copyright (c) 2026 deepmotion developers" in licence
    )
    demo = build_parser()._subparsers._group_actions[0].choices["demo"]
    default_out = next(a.default for a in demo._actions if a.dest == "out")
    ignored = (ROOT / ".gitignore").read_text().split()
    assert f"{default_out}/" in ignored or default_out in ignored


def _options(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, (*prefix, name))
        elif not isinstance(action, argparse._HelpAction | argparse._VersionAction):
            yield prefix, action


def test_every_option_has_help_text() -> None:
    missing = [
        f"{' '.join(p)} {'/'.join(a.option_strings) or a.dest}"
        for p, a in _options(build_parser())
        if not a.help
    ]
    assert missing == []
    assert len(list(_options(build_parser()))) > 60


def _anchors(path: Path) -> set[str]:
    """The anchors a Markdown renderer makes of a file's headings (outside code blocks)."""
    text = FENCE.sub("", path.read_text())
    return {
        re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-")
        for h in re.findall(r"^#+ (.+)$", text, re.M)
    }


def test_every_link_between_the_docs_reaches_a_file_and_a_heading() -> None:
    broken = []
    for doc in DOCS:
        for link in re.findall(r"\]\(([^)\s]+)\)", FENCE.sub("", doc.read_text())):
            if re.match(r"[a-z]+://", link):
                continue
            name, _, anchor = link.partition("#")
            target = doc.parent / name if name else doc
            if not target.exists() or (
                anchor and target.suffix == ".md" and anchor not in _anchors(target)
            ):
                broken.append(f"{doc.name}: {link}")
    assert broken == []


def test_the_readme_is_read_in_two_minutes() -> None:
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) < 200
    first_screen = "\n".join(lines[:40])
    for what in ("pip install", "deepmotion demo", "pytest", "report.html"):
        assert what in first_screen, what
