"""The replay mode's results.json is unchanged by the reactive crowd, for a fixed seed.

``data/replay_results_golden.json`` holds the ``methods`` entries of results.json written by
the code before the crowd existed (commit 4dadf8e): ``deepmotion evaluate --method M`` on the
synthetic scene (seed 0, the default split, 150-step episodes), without the wall-clock
``seconds``. The same command now, with ``--crowd replay`` and without, must write the same
entries number for number (floats to 1e-12 relative: the last digits of a sum move with the
numpy build); the only additions are the ``disturbance`` keys, null in replay,
and the ``pace`` (median and interval) added later.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deepmotion.cli.main import main
from tests.helpers import assert_same_numbers

GOLDEN = json.loads((Path(__file__).parent / "data" / "replay_results_golden.json").read_text())


# Figures added after the golden file was written (each checked where it is defined).
ADDED_LATER = ("pace",)


def _without_disturbance(entry: dict) -> dict:
    """``entry`` with every ``disturbance`` key (all null) and every figure added later taken
    out, at any depth."""
    out = {}
    for key, value in entry.items():
        if key == "disturbance":
            assert value is None, "replay has no disturbance"
            continue
        if key in ADDED_LATER:
            continue
        out[key] = _without_disturbance(value) if isinstance(value, dict) else value
    return out


@pytest.mark.parametrize("method", sorted(GOLDEN["methods"]))
@pytest.mark.parametrize("crowd", [None, "replay"])
@pytest.mark.slow
def test_replay_results_json_is_the_same_as_before(
    synthetic_dir: Path, tmp_path: Path, method: str, crowd: str | None, capsys
) -> None:
    out = tmp_path / "out"
    args = ["evaluate", "--method", method, "--data", str(synthetic_dir), "--out", str(out)]
    args += ["--max-steps", "150", "--no-figures", "--seed", "0"]
    assert main(args + ([] if crowd is None else ["--crowd", crowd])) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["config"]["sim"]["crowd"] == "replay"
    entry = dict(results["methods"][method])
    entry.pop("seconds")
    assert_same_numbers(_without_disturbance(entry), GOLDEN["methods"][method])
