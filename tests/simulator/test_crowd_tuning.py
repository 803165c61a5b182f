"""Tuning every crowd model (``crowd tune --crowd``, ``--grid``) and the error breakdown
(``crowd calibrate --breakdown``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from deepmotion import DeepMotionError, load_scene
from deepmotion.cli.main import main
from deepmotion.simulator.calibrate import (
    BREAKDOWN_WALKERS,
    breakdown,
    calibrate,
    settings_of,
    tune,
    with_orca_params,
)
from deepmotion.simulator.crowd import CROWD_MODELS
from deepmotion.simulator.orca_crowd import OrcaConfig
from tests.helpers import write_scene
from tests.simulator.test_crowd import _empty_scene, _walk


def _head_on(tmp_path: Path) -> str:
    """Two people meeting nearly head on (0.1 m off one line) at 1.25 m/s; the folder."""
    rows = _walk(1, (0.0, 5.0), (0.5, 0.0), 21) + _walk(2, (10.0, 5.1), (-0.5, 0.0), 21)
    _empty_scene(tmp_path, rows, "meet")
    return str(tmp_path / "meet")


def test_orca_settings_are_checked_by_name_and_kind() -> None:
    orca = with_orca_params(time_horizon_s=1.0, max_neighbors=5.0)
    assert orca.time_horizon_s == 1.0 and orca.max_neighbors == 5
    assert isinstance(orca.max_neighbors, int)
    assert orca.margin_m == OrcaConfig().margin_m  # the rest as given (default)
    with pytest.raises(DeepMotionError, match="unknown ORCA parameter horizon"):
        with_orca_params(horizon=1.0)
    with pytest.raises(DeepMotionError, match="whole number"):
        with_orca_params(max_neighbors=2.5)
    config, orca = settings_of({"k_m2": 0.3, "margin_m": 0.0}, CROWD_MODELS["power_law"])
    assert config.power_law.k_m2 == 0.3 and orca.margin_m == 0.0


def test_an_orca_tune_round_trips_its_settings(tmp_path: Path) -> None:
    pytest.importorskip("pyrvo")
    scene = load_scene(_head_on(tmp_path))
    grid = {"time_horizon_s": (0.5, 2.0), "margin_m": (0.0, 0.1)}
    trials = tune([scene], grid, crowd="orca")
    assert len(trials) == 4
    assert {(t.params["time_horizon_s"], t.params["margin_m"]) for t in trials} == {
        (0.5, 0.0),
        (0.5, 0.1),
        (2.0, 0.0),
        (2.0, 0.1),
    }
    for trial in trials:
        # The setting a trial names gives back its calibration, figure for figure.
        config, orca = settings_of(trial.params, CROWD_MODELS["social_force"])
        again = calibrate(scene, config, free=False, crowd="orca", orca=orca)
        assert again.as_dict() == pytest.approx(trial.scenes[0].as_dict(), nan_ok=True)
        assert trial.scenes[0].contacts_per_person == 0.0  # ORCA: the two pass
    # The margin is personal space: with 0.1 m more on every radius they pass wider.
    wide = [t for t in trials if t.params["margin_m"] == 0.1]
    close = [t for t in trials if t.params["margin_m"] == 0.0]
    assert min(t.objective_m for t in wide) != max(t.objective_m for t in close)


def test_crowd_tune_takes_any_grid_and_refuses_a_bad_one(tmp_path: Path, capsys) -> None:
    folder = _head_on(tmp_path)
    out = tmp_path / "tune.json"
    args = ["crowd", "tune", folder, "--crowd", "power_law", "--out", str(out)]
    assert main([*args, "--grid", "k_m2=0,0.5", "max_accel_mps2=5"]) == 0
    saved = json.loads(out.read_text())
    assert saved["crowd"] == "power_law" and saved["model"] == "power_law"
    assert saved["grid"] == {"k_m2": [0.0, 0.5], "max_accel_mps2": [5.0]}
    contacts = {t["params"]["k_m2"]: t["scenes"][0]["contacts_per_person"] for t in saved["trials"]}
    assert contacts[0.0] > 0.0 == contacts[0.5]  # without the term they walk into each other
    capsys.readouterr()
    bad = tmp_path / "bad.json"
    for grid, message in (
        ("time_horizon_s=1", "unknown parameter 'time_horizon_s' for --crowd reactive"),
        ("k_m2=a,b", "NAME=V1,V2"),
    ):
        assert main(["crowd", "tune", folder, "--grid", grid, "--out", str(bad)]) == 1
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1
        assert not bad.exists()


def test_the_breakdown_of_walkers_at_constant_velocity(tmp_path: Path, capsys) -> None:
    # Three walkers on straight lines at constant speeds, nobody near anybody.
    rows = []
    for k in range(16):
        rows += [(10 * k, 1, 0.5 * k, 0.0), (10 * k, 2, 0.5 * k, 3.0)]
        rows += [(10 * k, 3, 30.0, -4.0 + 0.4 * k)]
    scene = load_scene(write_scene(tmp_path / "walkers", None, np.eye(3), rows))
    by = {r.walkers: r for r in breakdown(scene)}
    assert list(by) == list(BREAKDOWN_WALKERS)
    # The recording is the straight line at constant speed: both straight lines are exact.
    for name in ("straight line, preferred speed", "straight line, timed"):
        assert by[name].error_m < 1e-9 and by[name].parts.path_m < 1e-9
    # The simulated walkers start from rest (annotated velocity 0): they lag behind, along
    # their line, not across it; with nobody to avoid the crowd is the ignoring walkers.
    crowd, ignoring = by["crowd"], by["ignoring"]
    assert crowd.error_m == pytest.approx(calibrate(scene).mean_error_m)
    assert crowd.error_m == pytest.approx(ignoring.error_m, abs=0.01)
    assert crowd.parts.ahead_m < -0.05 and crowd.parts.cross_m < 0.01
    assert crowd.parts.along_m == pytest.approx(crowd.error_m, abs=0.01)
    assert crowd.parts.path_m < 0.01  # on the recorded path, only late
    assert main(["crowd", "calibrate", str(tmp_path / "walkers"), "--breakdown"]) == 0
    printed = capsys.readouterr().out
    assert all(name in printed for name in BREAKDOWN_WALKERS)


def test_the_tuned_settings_round_trip_through_what_is_printed(tmp_path: Path, capsys) -> None:
    from deepmotion.simulator.crowd import TUNED_POWER_LAW, CrowdConfig
    from deepmotion.simulator.power_law import PowerLawConfig
    from deepmotion.simulator.social_force import SocialForceConfig

    # The tune's winners (docs/crowd.md) are the defaults, and a trial's setting names them.
    tuned = {"k_m2": 0.5, "tau0_s": 3.0, "max_accel_mps2": 2.0}
    config, orca = settings_of(tuned, CROWD_MODELS["power_law"])
    assert config == CROWD_MODELS["power_law"] and config.power_law == TUNED_POWER_LAW
    assert orca == OrcaConfig() and orca.margin_m == 0.0 and orca.robot_margin_m == 0.05
    folder = _head_on(tmp_path)
    assert main(["crowd", "calibrate", folder, "--crowd", "power_law", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)["crowd"]
    rebuilt = CrowdConfig(
        **{
            **printed,
            "forces": SocialForceConfig(**printed["forces"]),
            "power_law": PowerLawConfig(**printed["power_law"]),
        }
    )
    assert rebuilt == CROWD_MODELS["power_law"]
    pytest.importorskip("pyrvo")
    assert main(["crowd", "calibrate", folder, "--crowd", "orca", "--json"]) == 0
    assert OrcaConfig(**json.loads(capsys.readouterr().out)["orca"]) == OrcaConfig()


@pytest.mark.parametrize("model", ["social_force", "power_law", "orca"])
def test_a_nearly_head_on_pair_passes_without_contact_in_each_tuned_model(
    tmp_path: Path, model: str
) -> None:
    from deepmotion.simulator.orca_crowd import OrcaCrowd
    from tests.simulator.test_crowd import _run_crowd

    # 0.05 m off one line, at each other at 1.25 m/s (exactly on one line the tuned power
    # law, with no sidestep and no distance repulsion, lets them walk into each other:
    # docs/crowd.md).
    rows = _walk(1, (0.0, 5.0), (0.5, 0.0), 21) + _walk(2, (10.0, 5.05), (-0.5, 0.0), 21)
    scene = _empty_scene(tmp_path, rows, "pair")
    if model == "orca":
        pytest.importorskip("pyrvo")
        crowd, xy = _run_crowd(scene, 60, CROWD_MODELS["social_force"], kind=OrcaCrowd)
    else:
        crowd, xy = _run_crowd(scene, 60, CROWD_MODELS[model])
    gap = np.linalg.norm(xy[:, 0] - xy[:, 1], axis=-1)
    assert np.isfinite(gap).sum() > 10
    # Never closer than touching (ORCA, with no margin since its tuning, passes at exactly
    # touching, 0.4 m less a few 1e-7 m, as its head-on test of before allows).
    assert np.nanmin(gap) > CROWD_MODELS["social_force"].forces.person_d_m - 1e-6
    assert crowd.reached[0].all()  # both at their goals, on the far side
    assert np.nanmax(np.abs(xy[..., 1] - 5.0)) > 0.1  # they stepped aside
