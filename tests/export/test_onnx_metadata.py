"""An ONNX file whose deepmotion metadata disagrees with its graph is refused at load, naming the
file, not at the first step with ONNX Runtime's INVALID_ARGUMENT."""

from __future__ import annotations

import io
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnxruntime")
onnx = pytest.importorskip("onnx")

from deepmotion.cli.main import main  # noqa: E402
from deepmotion.errors import DeepMotionError  # noqa: E402
from deepmotion.models.onnx_export import export_model  # noqa: E402
from deepmotion.models.onnx_policy import OnnxPolicy  # noqa: E402
from tests.export.test_onnx import small_model  # noqa: E402


def _export(method: str, path: Path) -> Path:
    return export_model(small_model(method), path, method=method)


def _edit_metadata(path: Path, **changes: str | None) -> Path:
    proto = onnx.load(str(path))
    props = {p.key: p.value for p in proto.metadata_props}
    for key, value in changes.items():
        if value is None:
            props.pop(key, None)
        else:
            props[key] = value
    del proto.metadata_props[:]
    for key, value in props.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.save(proto, str(path))
    return path


class WrongWidth(torch.nn.Module):
    """A feed-forward 'network' whose state input is (B, 2, 720), not (B, 2, 721)."""

    def __init__(self) -> None:
        super().__init__()
        self.linear = torch.nn.Linear(2 * 720, 361)

    def forward(self, state: torch.Tensor):
        out = self.linear(state.flatten(1))
        return out[:, :360], out[:, 360]


def _wrong_width(path: Path) -> Path:
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notices
        torch.onnx.export(
            WrongWidth().eval(),
            (torch.zeros(2, 2, 720),),
            buffer,
            dynamo=False,
            input_names=["state"],
            output_names=["direction_logits", "speed_mps"],
            dynamic_axes={n: {0: "batch"} for n in ("state", "direction_logits", "speed_mps")},
        )
    path.write_bytes(buffer.getvalue())
    meta = {"method": "grp", "recurrent": "false", "hidden_shape": "null", "producer": "deepmotion"}
    return _edit_metadata(path, **meta)


BROKEN = {
    "says_recurrent_but_has_no_hidden_input": lambda p: _edit_metadata(
        _export("grp", p), recurrent="true", hidden_shape="[4, 8]"
    ),
    "says_feedforward_but_has_a_hidden_input": lambda p: _edit_metadata(
        _export("deepmotion_lstm", p), recurrent="false", hidden_shape="null"
    ),
    "hidden_shape_differs_from_the_graph": lambda p: _edit_metadata(
        _export("deepmotion_lstm", p), hidden_shape="[4, 99]"
    ),
    "state_input_is_not_2_by_721": _wrong_width,
    "metadata_lacks_the_method": lambda p: _edit_metadata(_export("grp", p), method=None),
    "hidden_shape_is_not_json": lambda p: _edit_metadata(_export("grp", p), hidden_shape="[4,"),
}


@pytest.mark.parametrize("case", list(BROKEN))
@pytest.mark.slow
def test_metadata_that_disagrees_with_the_graph_is_refused_at_load(
    tmp_path: Path, case: str
) -> None:
    path = BROKEN[case](tmp_path / "broken.onnx")
    with pytest.raises(DeepMotionError) as err:
        policy = OnnxPolicy(path)
        # What happens today: the file loads, and the first step fails inside ONNX Runtime.
        policy.reset(1)
        state = np.zeros((1, 2, 721), np.float32)
        policy.act(SimpleNamespace(state=state, active=np.ones(1, bool)))  # type: ignore[arg-type]
    assert err.value.file == str(path) and "\n" not in str(err.value)
    assert "metadata" in str(err.value)


@pytest.mark.slow
def test_evaluate_with_a_broken_onnx_file_is_one_error_and_no_folder(
    synthetic_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    path = BROKEN["says_recurrent_but_has_no_hidden_input"](tmp_path / "broken.onnx")
    out = tmp_path / "eval"
    argv = ["evaluate", "--onnx", str(path), "--data", str(synthetic_dir), "--out", str(out)]
    assert main([*argv, "--max-steps", "5", "--no-figures"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and str(path) in err
    assert not out.exists()


@pytest.mark.parametrize("method", ["deepmotion_lstm", "grp"])
@pytest.mark.slow
def test_a_sound_export_passes_the_check(tmp_path: Path, method: str) -> None:
    policy = OnnxPolicy(_export(method, tmp_path / "ok.onnx"))
    policy.reset(3)
    state = np.zeros((3, 2, 721), np.float32)
    action = policy.act(SimpleNamespace(state=state, active=np.ones(3, bool)))  # type: ignore[arg-type]
    assert action.heading_deg.shape == (3,) and np.all(action.speed_mps >= 0)
