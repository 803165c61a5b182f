"""Scene files that cannot be read, folders where files belong and oversized maps: one error
naming the file."""

from __future__ import annotations

import builtins
import io
import struct
import zlib
from pathlib import Path

import pytest

from deepmotion import DeepMotionError, load_scene
from deepmotion.cli.main import main
from deepmotion.data import scene as scene_module
from deepmotion.data.scene import load_scenes
from tests.data.test_scene import _tiny


def _refuse_opening(monkeypatch: pytest.MonkeyPatch, target: Path, error: type[OSError]) -> None:
    """Make every open() of ``target`` (pathlib's and PIL's alike) raise ``error``."""
    real_open = builtins.open

    def guarded(file, *args, **kwargs):
        if isinstance(file, str | Path) and Path(file) == target:
            raise error(13, "Permission denied", str(file))
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", guarded)
    monkeypatch.setattr(io, "open", guarded)


@pytest.mark.parametrize("name", ["obsmat.txt", "H.txt", "map.png", "groups.txt"])
def test_an_unreadable_scene_file_is_named(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture, name: str
) -> None:
    folder = _tiny(tmp_path / "s")
    (folder / "groups.txt").write_text("1 2\n")
    _refuse_opening(monkeypatch, folder / name, PermissionError)
    with pytest.raises(DeepMotionError) as err:
        load_scene(folder)
    assert err.value.file == str(folder / name) and "Permission denied" in str(err.value)
    assert main(["data", "check", str(folder)]) == 1
    printed = capsys.readouterr().err
    assert printed.count("\n") == 1 and "Traceback" not in printed and name in printed


@pytest.mark.parametrize("name", ["obsmat.txt", "H.txt", "map.png", "destinations.txt"])
def test_a_folder_where_a_scene_file_belongs_is_named(tmp_path: Path, name: str) -> None:
    folder = _tiny(tmp_path / "s")
    (folder / name).unlink(missing_ok=True)
    (folder / name).mkdir()
    with pytest.raises(DeepMotionError, match="is a folder; expected a file") as err:
        load_scene(folder)
    assert err.value.file == str(folder / name)


def test_an_unlistable_data_folder_is_named(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _tiny(tmp_path / "root" / "a")
    root = tmp_path / "root"
    real_iterdir = Path.iterdir

    def iterdir(self: Path):
        if self == root:
            raise PermissionError(13, "Permission denied", str(self))
        return real_iterdir(self)

    monkeypatch.setattr(Path, "iterdir", iterdir)
    with pytest.raises(DeepMotionError, match="cannot list the folder") as err:
        load_scenes([root])
    assert err.value.file == str(root)


def _png_header_only(path: Path, width: int, height: int) -> Path:
    """A PNG whose IHDR claims ``width`` x ``height`` grey pixels, with a tiny IDAT."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    body = chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 16)) + chunk(b"IEND", b"")
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + body)
    return path


@pytest.mark.parametrize("size", [(14000, 14000), (6000, 5000)])
def test_an_oversized_map_is_refused_with_the_pixel_limit(
    tmp_path: Path, capsys: pytest.CaptureFixture, size: tuple[int, int]
) -> None:
    folder = _tiny(tmp_path / "s")
    _png_header_only(folder / "map.png", *size)
    with pytest.raises(DeepMotionError, match="MAX_MAP_PIXELS") as err:
        load_scene(folder)
    assert err.value.file == str(folder / "map.png") and "25,000,000" in str(err.value)
    assert scene_module.MAX_MAP_PIXELS == 25_000_000  # the documented limit
    assert main(["data", "check", str(folder)]) == 1
    printed = capsys.readouterr().err
    assert printed.count("\n") == 1 and "Traceback" not in printed
