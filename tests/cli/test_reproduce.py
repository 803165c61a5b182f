"""``deepmotion reproduce``, ``evaluate`` and ``demo`` end to end on the synthetic scene."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest

from deepmotion.cli.main import main
from deepmotion.evaluation.results import load_results
from deepmotion.pipeline.reproduce import ReproduceConfig

# Every row of the table, in table order: ours first, each network's variants right after it.
ROW_ORDER = [
    "deepmotion_plus",
    "deepmotion_plus@6m",
    "deepmotion_plus@blind",
    "deepmotion_plus@nodetour",
    "deepmotion_lstm",
    "deepmotion_lstm@6m",
    "deepmotion_lstm@blind",
    "deepmotion_conv",
    "deepmotion_conv@blind",
    "grp",
    "grp@blind",
    "emp",
    "emp@blind",
    "dwa",
    "sfm",
    "straight_line",
    "straight_line_oracle",
    "human_replay",
]
ROWS = set(ROW_ORDER)


@pytest.mark.slow
def test_reproduce_without_data_exits_nonzero_with_the_download_hint(tmp_path: Path) -> None:
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "XDG_CACHE_HOME": str(tmp_path / "c")}
    proc = subprocess.run(
        [sys.executable, "-m", "deepmotion.cli.main", "reproduce", "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        env=env,
    )
    assert proc.returncode != 0
    assert "deepmotion data download" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_evaluate_a_baseline_writes_results(synthetic_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "eval"
    args = ["evaluate", "--method", "human_replay", "--data", str(synthetic_dir), "--out", str(out)]
    assert main(args) == 0
    results = load_results(out / "results.json")
    assert results["methods"]["human_replay"]["spd"] == 0.0
    episodes = json.loads((out / "episodes.json").read_text())["human_replay"]
    assert len(episodes) == results["methods"]["human_replay"]["n"]
    mean_contacts = sum(e["collisions"] for e in episodes) / len(episodes)
    assert mean_contacts == results["methods"]["human_replay"]["collisions"]
    assert (out / "results.md").is_file() and (out / "figures" / "paths.png").is_file()
    assert "human_replay" in capsys.readouterr().out
    # An existing, non-empty output folder is never written into without --overwrite.
    assert main(args) == 1
    assert "--overwrite" in capsys.readouterr().err
    assert main([*args, "--overwrite", "--split", "all", "--lidar-range", "6"]) == 0
    again = load_results(out / "results.json")
    assert again["methods"]["human_replay"]["n"] > results["methods"]["human_replay"]["n"]
    assert again["config"]["sim"]["lidar_range_m"] == 6.0


def test_evaluate_needs_a_checkpoint_or_a_method(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        main(["evaluate", "--out", str(tmp_path / "x")])


@pytest.fixture(scope="module")
def quick_run(synthetic_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("reproduce") / "out"
    # The smallest settings: --quick (1 epoch, few people), 4 test people, 20-step episodes,
    # two rounds of one epoch for deepmotion_plus; both worlds (replayed and reactive people).
    args = ["reproduce", "--data", str(synthetic_dir), "--out", str(out), "--quick"]
    small = ["--test-people", "4", "--max-steps", "20", "--plus-round-epochs", "1", "1"]
    small += ["--crowd", "reactive", "replay"]
    code = main([*args, "--no-progress", *small])
    assert code == 0
    return out


@pytest.mark.slow
def test_reproduce_quick_writes_results_and_figures(quick_run: Path) -> None:
    results = load_results(quick_run / "results.json")
    assert list(results["methods"]) == ROW_ORDER
    assert results["methods"]["deepmotion_lstm@6m"]["lidar_range_m"] == 6.0
    assert results["methods"]["deepmotion_plus@6m"]["lidar_range_m"] == 6.0
    # deepmotion_plus with and without the detour round walls; its settings are recorded
    assert results["methods"]["deepmotion_plus@nodetour"]["detour"] is False
    assert "detour" not in results["methods"]["deepmotion_plus"]
    assert results["config"]["detour"]["min_wall_m"] > 0
    for key, entry in results["methods"].items():
        assert entry.get("lidar_sees_people", True) is not key.endswith("@blind"), key
        # Every row is paired with straight_line on the same people and has the subset.
        assert entry["vs_straight_line"]["n"] == entry["n"], key
        assert entry["interaction"]["within_m"] == 1.0, key
        assert "collisions_close" in entry["ci95"], key
    assert results["methods"]["straight_line"]["vs_straight_line"]["dtw"] == 0.0
    assert results["config"]["blind_sim"]["lidar_sees_people"] is False
    assert results["config"]["protocol"] == {
        "name": "pooled_split",
        "train_scenes": ["synthetic"],
        "test_scenes": ["synthetic"],
        "roles": {"synthetic": "train+test"},
    }
    assert results["config"]["training"]["deepmotion_plus"]["rounds"] == 2
    assert results["config"]["reproduce"]["plus_round_epochs"] == [1, 1]
    assert results["methods"]["human_replay"]["dtw"] == 0.0
    n = {e["n"] for e in results["methods"].values()}
    assert len(n) == 1  # every row on the same test people
    md = (quick_run / "results.md").read_text()
    # Toy-scene numbers are not set beside the paper's ETH figures, nor called Table I.
    assert "| `deepmotion_lstm@6m` |" in md and "Table I" not in md
    assert md.startswith("# deepmotion reproduce: every method on synthetic (quick")
    # The page beside results.json: every row, every test person.
    page = (quick_run / "report.html").read_text()
    assert page.startswith("<!DOCTYPE html>") and "deepmotion reproduce" in page
    assert all(f'"{key}"' in page for key in ROW_ORDER)
    for name in ("paths.png", "scan.png"):
        assert (quick_run / "figures" / name).stat().st_size > 10_000
    split = json.loads((quick_run / "split.json").read_text())
    assert split["test"] == results["split"]["test"]
    for method in ("deepmotion_lstm", "deepmotion_conv", "grp", "emp", "deepmotion_plus"):
        assert (quick_run / "runs" / method / "metrics.json").is_file()
    assert "| `deepmotion_plus@blind` |" in md and "## Interaction subset" in md
    episodes = json.loads((quick_run / "episodes.json").read_text())
    assert set(episodes) == ROWS
    flags = {key: [e["interaction"] for e in rows] for key, rows in episodes.items()}
    assert len({tuple(f) for f in flags.values()}) == 1  # the same subset for every row


@pytest.mark.slow
def test_reproduce_in_both_worlds_keeps_replay_in_methods_and_adds_reactive(
    quick_run: Path,
) -> None:
    results = load_results(quick_run / "results.json")
    assert results["config"]["sim"]["crowd"] == "replay"
    assert results["config"]["reproduce"]["crowds"] == ["replay", "reactive"]
    assert "crowd_model" in results["config"]
    reactive = results["reactive"]
    assert reactive["sim"]["crowd"] == "reactive"
    assert list(reactive["methods"]) == ROW_ORDER
    for key, entry in results["methods"].items():
        assert entry["disturbance"] is None, key  # replay: the metric does not exist
        other = reactive["methods"][key]
        assert other["n"] == entry["n"] and other["disturbance"]["n"] == entry["n"], key
        assert other["vs_straight_line"]["n"] == entry["n"], key
        assert other.get("lidar_sees_people", True) is not key.endswith("@blind"), key
    assert reactive["methods"]["human_replay"]["spd"] == 0.0
    # The recorded tracks among the reactive crowd meet other (simulated) people.
    episodes = json.loads((quick_run / "episodes_reactive.json").read_text())
    assert set(episodes) == ROWS
    assert all(e["disturbance"] is not None for rows in episodes.values() for e in rows)
    md = (quick_run / "results.md").read_text()
    assert "## In a reactive crowd" in md and "costs the people near it" in md


@pytest.mark.slow
def test_evaluate_a_checkpoint_uses_its_saved_split(
    quick_run: Path, synthetic_dir: Path, tmp_path: Path
) -> None:
    ckpts = sorted((quick_run / "runs" / "emp").glob("best.pt"))
    assert ckpts
    out = tmp_path / "ev"
    assert (
        main(
            [
                "evaluate",
                "--checkpoint",
                str(ckpts[0]),
                "--data",
                str(synthetic_dir),
                "--out",
                str(out),
                "--no-figures",
                "--max-steps",
                "20",
            ]
        )
        == 0
    )
    results = load_results(out / "results.json")
    split = json.loads((quick_run / "split.json").read_text())
    assert results["methods"]["emp"]["n"] == len(split["test"])


@pytest.mark.slow
def test_evaluate_runs_reproduces_rows_again_on_the_same_people(
    quick_run: Path, tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two of the run's checkpoints and a baseline in one evaluate, without --data (the
    checkpoints record their scenes) and with the run's --test-people and seed: the same
    episodes and the same figures as the run's own rows."""
    monkeypatch.delenv("DEEPMOTION_DATA", raising=False)
    out = tmp_path / "again"
    runs = quick_run / "runs"
    argv = [
        "evaluate",
        "--checkpoint",
        str(runs / "emp" / "best.pt"),
        str(runs / "grp" / "best.pt"),
    ]
    argv += ["--method", "sfm", "--test-people", "4", "--max-steps", "20", "--no-figures"]
    assert main([*argv, "--out", str(out)]) == 0
    assert "split: synthetic" in capsys.readouterr().out
    ours = load_results(out / "results.json")["methods"]
    theirs = load_results(quick_run / "results.json")["methods"]
    assert set(ours) == {"emp", "grp", "sfm"}
    episodes = json.loads((out / "episodes.json").read_text())
    reproduced = json.loads((quick_run / "episodes.json").read_text())
    for key in ours:
        assert [(e["scene"], e["person_id"], e["dtw"]) for e in episodes[key]] == [
            (e["scene"], e["person_id"], e["dtw"]) for e in reproduced[key]
        ], key
        assert ours[key]["dtw"] == pytest.approx(theirs[key]["dtw"], rel=1e-12), key
        paired = ours[key]["vs_straight_line"]["dtw"]
        assert paired == pytest.approx(theirs[key]["vs_straight_line"]["dtw"], rel=1e-9), key


@pytest.mark.slow
def test_demo_runs(tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    small = dataclasses.replace(
        ReproduceConfig.quick_config(0),
        max_test_people=3,
        max_steps=30,
        n_resamples=100,
        plus_round_epochs=(1,),
    )
    monkeypatch.setattr(ReproduceConfig, "quick_config", classmethod(lambda cls, seed=0: small))
    bars = []

    class Bar:  # the progress bar, counted
        def __init__(self, total, desc, **_):
            self.total, self.desc, self.done = total, desc, 0
            bars.append(self)

        def update(self, steps=1):
            self.done += steps

        def set_postfix_str(self, _):
            pass

        def close(self):
            pass

    monkeypatch.setattr("deepmotion.pipeline.reproduce.tqdm", Bar)
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "results.md" in text and "| `deepmotion_lstm` |" in text
    results = load_results(out / "results.json")
    assert results["methods"]["sfm"]["n"] > 0
    # The demo names itself, and its bar's total is the tasks it did.
    assert results["config"]["command"] == "demo"
    assert "<title>deepmotion demo: " in (out / "report.html").read_text()
    assert [(b.desc, b.done) for b in bars] == [("demo", bars[0].total)]


def test_table_i_only_on_the_paper_data(synthetic_scene) -> None:
    from deepmotion.pipeline.reproduce import is_eth, reproduce_title

    eth = [dataclasses.replace(synthetic_scene, name=n) for n in ("seq_hotel", "seq_eth")]
    assert is_eth(eth) and not is_eth([synthetic_scene]) and not is_eth(eth[:1])
    assert reproduce_title(ReproduceConfig(), eth) == "deepmotion reproduce: Table I on ETH BIWI"
    quick = reproduce_title(ReproduceConfig.quick_config(), [synthetic_scene])
    assert "Table I" not in quick and "quick" in quick and "synthetic" in quick
