"""Output paths that cannot be written are one error naming them, found before the work; files
are never overwritten without --overwrite; a failed command leaves no empty folder behind."""

from __future__ import annotations

from pathlib import Path

import pytest

from deepmotion.cli.main import main
from deepmotion.models.checkpoint import save_checkpoint
from tests.export.test_onnx import small_model
from tests.helpers import one_line_error
from tests.models.tiny import TINY

READ_ONLY = Path("/sys/deepmotion-test-output")  # sysfs refuses mkdir, even to root


def _read_only_or_skip() -> Path:
    try:
        READ_ONLY.mkdir()
    except OSError:
        return READ_ONLY
    READ_ONLY.rmdir()
    pytest.skip("no read-only location found (/sys accepts new folders here)")


def _impossible(kind: str, tmp_path: Path, name: str) -> Path:
    """An output path of ``kind`` that cannot be written; ``name`` is the last component."""
    if kind == "under_a_file":
        (tmp_path / "a_file").write_text("mine\n")
        return tmp_path / "a_file" / name
    if kind == "read_only":
        return _read_only_or_skip() / name
    raise AssertionError(kind)


@pytest.fixture
def checkpoint(tmp_path: Path) -> Path:
    return save_checkpoint(tmp_path / "grp.pt", small_model("grp"), TINY["grp"])


@pytest.mark.parametrize("kind", ["under_a_file", "read_only"])
@pytest.mark.parametrize("command", ["train", "evaluate", "data synthetic", "demo"])
def test_an_output_folder_that_cannot_be_written_is_one_error_before_the_work(
    synthetic_dir: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture,
    monkeypatch: pytest.MonkeyPatch,
    kind: str,
    command: str,
) -> None:
    out = _impossible(kind, tmp_path, "out")
    ran = []
    monkeypatch.setattr("deepmotion.pipeline.evaluate.evaluate", lambda *a, **k: ran.append(1))
    monkeypatch.setattr(
        "deepmotion.pipeline.reproduce.run_reproduce", lambda *a, **k: ran.append(1)
    )
    argv = {
        "train": ["train", "--method", "emp", "--data", str(synthetic_dir), "--epochs", "1"],
        "evaluate": ["evaluate", "--method", "human_replay", "--data", str(synthetic_dir)],
        "data synthetic": ["data", "synthetic"],
        "demo": ["demo", "--no-progress"],
    }[command]
    assert main([*argv, "--out", str(out)]) == 1
    one_line_error(capsys, str(out))
    assert not ran  # the error came before any evaluation
    if kind == "under_a_file":
        assert (tmp_path / "a_file").read_text() == "mine\n"


def test_an_output_folder_that_is_a_file_is_refused(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    mine = tmp_path / "mine.txt"
    mine.write_text("keep\n")
    for argv in (
        ["train", "--method", "emp", "--data", str(synthetic_dir)],
        ["evaluate", "--method", "human_replay", "--data", str(synthetic_dir)],
        ["data", "synthetic"],
    ):
        assert main([*argv, "--out", str(mine)]) == 1
        one_line_error(capsys, str(mine), "not a folder")
    assert mine.read_text() == "keep\n"


def test_an_existing_read_only_folder_fails_the_write_probe(
    synthetic_dir: Path, capsys: pytest.CaptureFixture
) -> None:
    folder = _read_only_or_skip().parent  # /sys: exists, is not empty, cannot be written
    argv = ["evaluate", "--method", "human_replay", "--data", str(synthetic_dir)]
    assert main([*argv, "--out", str(folder), "--overwrite"]) == 1
    one_line_error(capsys, str(folder), "cannot write here")


@pytest.mark.parametrize("kind", ["under_a_file", "read_only", "a_folder"])
def test_export_to_a_path_that_cannot_be_written_is_one_error(
    checkpoint: Path, tmp_path: Path, capsys: pytest.CaptureFixture, kind: str
) -> None:
    if kind == "a_folder":
        out = tmp_path / "taken.onnx"
        out.mkdir()
    else:
        out = _impossible(kind, tmp_path, "x.onnx")
    assert main(["export", "--checkpoint", str(checkpoint), "--onnx", str(out)]) == 1
    one_line_error(capsys, str(out if kind == "a_folder" else out.parent))


@pytest.mark.parametrize("kind", ["under_a_file", "read_only", "a_folder"])
def test_render_to_a_path_that_cannot_be_written_is_one_error(
    synthetic_dir: Path, synthetic_scene, tmp_path: Path, capsys, monkeypatch, kind: str
) -> None:
    if kind == "a_folder":
        out = tmp_path / "taken.gif"
        out.mkdir()
    else:
        out = _impossible(kind, tmp_path, "x.gif")
    ran = []
    monkeypatch.setattr("deepmotion.report.render.render_episode", lambda *a, **k: ran.append(1))
    argv = ["render", "--method", "straight_line", "--data", str(synthetic_dir), "--person"]
    assert main([*argv, str(synthetic_scene.people[0]), "--out", str(out)]) == 1
    one_line_error(capsys, str(out if kind == "a_folder" else out.parent))
    assert not ran


def test_export_never_overwrites_without_overwrite(
    checkpoint: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "model.onnx"
    out.write_bytes(b"my own model")
    argv = ["export", "--checkpoint", str(checkpoint), "--onnx", str(out)]
    assert main(argv) == 1
    one_line_error(capsys, str(out), "--overwrite")
    assert out.read_bytes() == b"my own model"
    assert main([*argv, "--overwrite"]) == 0
    assert out.read_bytes() != b"my own model"


@pytest.mark.slow
def test_render_never_overwrites_without_overwrite(
    synthetic_dir: Path, synthetic_scene, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "episode.gif"
    out.write_bytes(b"my own animation")
    argv = ["render", "--method", "straight_line", "--data", str(synthetic_dir), "--person"]
    argv += [str(synthetic_scene.people[0]), "--out", str(out), "--max-steps", "3"]
    assert main(argv) == 1
    one_line_error(capsys, str(out), "--overwrite")
    assert out.read_bytes() == b"my own animation"
    assert main([*argv, "--overwrite"]) == 0
    assert out.read_bytes()[:3] == b"GIF"


def test_data_synthetic_refuses_a_folder_holding_anything(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep\n")
    assert main(["data", "synthetic", "--out", str(out)]) == 1
    one_line_error(capsys, str(out), "new or empty")
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["data", "synthetic", "--out", str(empty)]) == 0


def test_a_failed_evaluate_leaves_no_folder_behind(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch
) -> None:
    out = tmp_path / "a" / "b" / "eval"
    argv = ["evaluate", "--data", str(synthetic_dir), "--out", str(out)]
    assert main([*argv, "--checkpoint", str(tmp_path / "missing.pt")]) == 1
    one_line_error(capsys, "missing.pt")
    assert not (tmp_path / "a").exists()

    from deepmotion.errors import DeepMotionError

    def broken(*args, **kwargs):
        raise DeepMotionError("the evaluation failed half-way")

    monkeypatch.setattr("deepmotion.pipeline.evaluate.evaluate", broken)
    assert main([*argv, "--method", "human_replay"]) == 1
    one_line_error(capsys, "half-way")
    assert not (tmp_path / "a").exists()


def test_a_full_disk_during_a_write_is_one_error_and_leaves_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    import errno

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device", "obsmat.txt")

    monkeypatch.setattr("deepmotion.io.os.fsync", full)
    out = tmp_path / "scene"
    assert main(["data", "synthetic", "--out", str(out)]) == 1
    one_line_error(capsys, "No space left on device")
    assert not out.exists()  # no half-written file, and not the folder the command made


def test_bench_out_that_cannot_be_written_is_one_error_before_the_benchmark(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch
) -> None:
    (tmp_path / "a_file").write_text("mine\n")
    ran = []
    monkeypatch.setattr("deepmotion.benchmarks.lidar.bench_lidar", lambda *a, **k: ran.append(1))
    out = tmp_path / "a_file" / "bench.json"
    assert main(["bench", "lidar", "--data", str(synthetic_dir), "--out", str(out)]) == 1
    one_line_error(capsys, str(out.parent))
    assert not ran


def test_a_split_file_that_is_not_text_is_one_error(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    split = tmp_path / "split.json"
    split.write_bytes(b"\xff\xfe\x00garbage")
    argv = ["train", "--method", "emp", "--data", str(synthetic_dir), "--split", str(split)]
    assert main([*argv, "--out", str(tmp_path / "run")]) == 1
    one_line_error(capsys, str(split))


@pytest.mark.parametrize(
    "argv",
    [
        ["bench", "lidar", "--repeats", "1"],
        ["bench", "crowd", "--repeats", "1"],
        ["bench", "detour", "--states", "1"],
        ["bench", "training", "--repeats", "1"],
        ["bench", "networks", "--methods", "emp", "--repeats", "1"],
        ["crowd", "tune", "--top", "1"],
    ],
    ids=lambda a: " ".join(a[:2]),
)
def test_bench_and_tune_never_overwrite_a_file_without_overwrite(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch, argv
) -> None:
    ran = []
    monkeypatch.setattr("deepmotion.benchmarks.lidar.bench_lidar", lambda *a, **k: ran.append(1))
    monkeypatch.setattr("deepmotion.simulator.calibrate.tune", lambda *a, **k: ran.append(1) or [])
    for target in (
        "deepmotion.benchmarks.crowd.bench_crowd",
        "deepmotion.benchmarks.detour.bench_detour",
        "deepmotion.benchmarks.training.bench_training",
        "deepmotion.benchmarks.networks.bench_networks",
    ):
        monkeypatch.setattr(target, lambda *a, **k: ran.append(1))
    thesis = tmp_path / "thesis.txt"
    thesis.write_text("precious\n")
    data = [str(synthetic_dir)] if argv[:2] == ["crowd", "tune"] else ["--data", str(synthetic_dir)]
    if argv[1] == "networks":
        data = []
    assert main([*argv, *data, "--out", str(thesis)]) == 1
    one_line_error(capsys, str(thesis), "--overwrite")
    assert thesis.read_text() == "precious\n"
    assert not ran  # refused before the work


def test_bench_with_overwrite_replaces_the_file(synthetic_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    out.write_text("old\n")
    argv = ["bench", "lidar", "--data", str(synthetic_dir), "--repeats", "1", "--batch", "4"]
    assert main([*argv, "--out", str(out), "--overwrite"]) == 0
    assert '"lidar"' in out.read_text()
