"""deepmotion_plus's settings from the command line (reproduce and sweep): the many-scene
sampling flags, --plus-pace and --plus-setting NAME=VALUE reach the trainer and the model,
and a bad name or value is one error before any work."""

from __future__ import annotations

from pathlib import Path

import pytest

from deepmotion.cli.main import main
from deepmotion.cli.reproduce_cmd import plus_settings
from deepmotion.errors import DeepMotionError
from deepmotion.pipeline.reproduce import ReproduceConfig, plus_config


def test_settings_go_to_the_model_or_the_trainer_by_name() -> None:
    model, trainer = plus_settings(
        ["view_range_m=none", "safety_weight=1", "mirror_fraction=0.5", "pace_features=true"]
    )
    assert model == {"view_range_m": None, "safety_weight": 1, "pace_features": True}
    assert trainer == {"mirror_fraction": 0.5}
    config = ReproduceConfig(
        plus_model=tuple(model.items()),
        plus_train=tuple(trainer.items()),
        plus_recorded_per_scene=1500,
        plus_rollout_people_per_scene=40,
    )
    net = config.plus_model_config()
    assert net is not None and net.view_range_m is None and net.safety_weight == 1.0
    assert net.pace_features is True
    train = plus_config(config)
    assert train.mirror_fraction == 0.5
    assert train.recorded_per_scene == 1500 and train.rollout_people_per_scene == 40
    # Nothing set: the defaults (None: PlusConfig()).
    assert ReproduceConfig().plus_model_config() is None
    assert plus_config(ReproduceConfig()).recorded_per_scene is None


@pytest.mark.parametrize(
    ("items", "words"),
    [
        (["warp_drive=1"], "no setting 'warp_drive'"),
        (["view_range_m"], "expects NAME=VALUE"),
        (["seed=3"], "no setting 'seed'"),  # the run's --seed, not the trainer's
    ],
)
def test_a_bad_setting_is_one_error(items: list[str], words: str) -> None:
    with pytest.raises(DeepMotionError, match=words):
        plus_settings(items)


@pytest.mark.parametrize(
    ("flags", "words"),
    [
        (["--plus-setting", "safety_weight=-1"], "PlusConfig needs"),
        (["--plus-states-per-scene", "0"], "--plus-states-per-scene must be >= 1"),
        (["--plus-rollout-people", "0"], "--plus-rollout-people must be >= 1"),
        (["--plus-setting", "nothing=1"], "no setting 'nothing'"),
    ],
)
def test_reproduce_refuses_bad_plus_settings_before_any_work(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture, flags, words
) -> None:
    out = tmp_path / "never"
    argv = ["reproduce", "--data", str(synthetic_dir), "--out", str(out), *flags]
    assert main([*argv, "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err
    assert not out.exists()
