"""``deepmotion data download`` against a local HTTP server serving archives built here."""

from __future__ import annotations

import hashlib
import http.server
import io
import tarfile
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from deepmotion.cli.main import main
from deepmotion.data import paths
from deepmotion.data.download import download_ewap, pinned_sha256, read_sums
from deepmotion.errors import DeepMotionError

FILES = {
    "seq_eth/obsmat.txt": b"1 1 0.0 0 0.0 0 0 0\n",
    "seq_eth/H.txt": b"1 0 0\n0 1 0\n0 0 1\n",
    "seq_hotel/obsmat.txt": b"2 3 1.0 0 1.0 0 0 0\n",
}
SUMS = {rel: hashlib.sha256(data).hexdigest() for rel, data in FILES.items()}


def _add(tar: tarfile.TarFile, name: str, data: bytes = b"", **kw: object) -> None:
    info = tarfile.TarInfo(name)
    info.size = len(data)
    for key, value in kw.items():
        setattr(info, key, value)
    tar.addfile(info, io.BytesIO(data) if info.isfile() else None)


def make_tgz(path: Path, prefix: str = "ewap_dataset/", extra=None, files=FILES) -> Path:
    with tarfile.open(path, "w:gz") as tar:
        _add(tar, prefix + "seq_eth/seq_eth.avi", b"\0" * 1000)  # the videos are not extracted
        for rel, data in files.items():
            _add(tar, prefix + rel, data)
        for args in extra or []:
            _add(tar, *args[:2], **(args[2] if len(args) > 2 else {}))
    return path


@pytest.fixture
def server(tmp_path: Path) -> Iterator[tuple[str, Path]]:
    """(base URL, folder it serves) of an HTTP server on 127.0.0.1."""
    root = tmp_path / "www"
    root.mkdir()

    class Handler(http.server.SimpleHTTPRequestHandler):
        def __init__(self, *a, **kw):
            super().__init__(*a, directory=str(root), **kw)

        def log_message(self, *args):  # keep pytest output clean
            pass

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}", root
    httpd.shutdown()
    httpd.server_close()


def _listing(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*")}


@pytest.mark.parametrize("prefix", ["ewap_dataset/", ""])
@pytest.mark.slow
def test_good_archive_lands_and_verifies(server, tmp_path, prefix):
    url, root = server
    make_tgz(root / "ewap.tgz", prefix=prefix)
    dest = tmp_path / "cache" / "ewap"
    result = download_ewap(dest, url=f"{url}/ewap.tgz", sums=SUMS, progress=False)
    assert result.dest == dest and not result.mismatched
    files = {p.relative_to(dest).as_posix() for p in dest.rglob("*") if p.is_file()}
    assert files == set(FILES)  # the video was not extracted
    for rel, data in FILES.items():
        assert (dest / rel).read_bytes() == data
    assert _listing(dest.parent) == {"ewap"} | {f"ewap/{p}" for p in _listing(dest)}  # no temp
    again = download_ewap(dest, url=f"{url}/missing.tgz", sums=SUMS, progress=False)
    assert again.already_present  # a verified copy is not fetched again


def test_tampered_file_is_refused_unless_overridden(server, tmp_path):
    url, root = server
    tampered = dict(FILES, **{"seq_eth/H.txt": b"2 0 0\n0 2 0\n0 0 1\n"})
    make_tgz(root / "bad.tgz", files=tampered)
    dest = tmp_path / "dest"
    with pytest.raises(DeepMotionError) as err:
        download_ewap(dest, url=f"{url}/bad.tgz", sums=SUMS, progress=False)
    message = str(err.value)
    assert "seq_eth/H.txt" in message and SUMS["seq_eth/H.txt"] in message
    assert hashlib.sha256(tampered["seq_eth/H.txt"]).hexdigest() in message
    assert "--allow-checksum-mismatch" in message
    assert not dest.exists() and _listing(tmp_path) == {"www", "www/bad.tgz"}
    result = download_ewap(
        dest, url=f"{url}/bad.tgz", sums=SUMS, allow_checksum_mismatch=True, progress=False
    )
    assert result.mismatched == ("seq_eth/H.txt",)
    assert (dest / "seq_eth/H.txt").read_bytes() == tampered["seq_eth/H.txt"]


@pytest.mark.parametrize(
    ("member", "reason"),
    [
        (("ewap_dataset/../../evil.txt", b"x"), "'..'"),
        (("/tmp/deepmotion_evil_absolute.txt", b"x"), "absolute"),
        (("ewap_dataset/seq_eth/link", b"", {"type": tarfile.SYMTYPE, "linkname": "/etc"}), "link"),
        (("ewap_dataset/hard", b"", {"type": tarfile.LNKTYPE, "linkname": "../x"}), "link"),
        (("ewap_dataset/fifo", b"", {"type": tarfile.FIFOTYPE}), "fifo"),
    ],
)
@pytest.mark.slow
def test_unsafe_members_refuse_the_archive(server, tmp_path, member, reason):
    url, root = server
    make_tgz(root / "evil.tgz", extra=[member])
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    dest = work / "dest"
    with pytest.raises(DeepMotionError, match=reason):
        download_ewap(dest, url=f"{url}/evil.tgz", sums=SUMS, progress=False)
    assert not dest.exists()
    assert _listing(tmp_path / "a") == {"b"}  # nothing written beside or above dest
    assert not Path("/tmp/deepmotion_evil_absolute.txt").exists()


def test_missing_files_and_bad_url_are_clear_errors(server, tmp_path):
    url, root = server
    make_tgz(root / "short.tgz", files={"seq_eth/obsmat.txt": FILES["seq_eth/obsmat.txt"]})
    with pytest.raises(DeepMotionError, match=r"seq_hotel/obsmat\.txt"):
        download_ewap(tmp_path / "d", url=f"{url}/short.tgz", sums=SUMS, progress=False)
    with pytest.raises(DeepMotionError, match="could not download"):
        download_ewap(tmp_path / "d", url=f"{url}/nothing.tgz", sums=SUMS, progress=False)
    (root / "junk.tgz").write_bytes(b"not an archive")
    with pytest.raises(DeepMotionError, match="archive"):
        download_ewap(tmp_path / "d", url=f"{url}/junk.tgz", sums=SUMS, progress=False)
    assert not (tmp_path / "d").exists()


def test_non_empty_dest_is_left_alone(server, tmp_path):
    url, root = server
    make_tgz(root / "ewap.tgz")
    dest = tmp_path / "dest"
    dest.mkdir()
    (dest / "mine.txt").write_text("keep me")
    with pytest.raises(DeepMotionError, match="not empty"):
        download_ewap(dest, url=f"{url}/ewap.tgz", sums=SUMS, progress=False)
    assert _listing(dest) == {"mine.txt"}


def test_cli_download_uses_pinned_sums_and_reports_mismatch(server, tmp_path, capsys):
    url, root = server
    fake = {rel: b"fake " + rel.encode() for rel in pinned_sha256()}
    make_tgz(root / "ewap.tgz", files=fake)  # every pinned sum mismatches
    dest = tmp_path / "dest"
    argv = ["data", "download", "--dest", str(dest), "--url", f"{url}/ewap.tgz", "--quiet"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "14 file(s) differ from the pinned checksums" in err and "Traceback" not in err
    assert not dest.exists()
    assert main([*argv, "--allow-checksum-mismatch"]) == 0
    out = capsys.readouterr().out
    assert out.count("differs from the pinned checksum") == 14
    assert (dest / "seq_hotel" / "map.png").read_bytes() == fake["seq_hotel/map.png"]


def test_cli_download_of_the_real_files_verifies(server, tmp_path, ewap_root, capsys):
    url, root = server
    real = {rel: (ewap_root / rel).read_bytes() for rel in pinned_sha256()}
    make_tgz(root / "ewap_dataset_full.tgz", files=real)
    dest = tmp_path / "ewap"
    argv = ["data", "download", "--dest", str(dest), "--url", f"{url}/ewap_dataset_full.tgz"]
    assert main([*argv, "--quiet"]) == 0
    assert "wrote 14 files" in capsys.readouterr().out
    assert main(["data", "check", str(dest)]) == 0
    assert "seq_hotel" in capsys.readouterr().out


def test_pinned_sums_cover_both_sequences():
    sums = pinned_sha256()
    assert len(sums) == 14
    names = ["obsmat.txt", "H.txt", "map.png", "destinations.txt", "groups.txt", "info.txt"]
    for seq in ("seq_eth", "seq_hotel"):
        for name in [*names, "reference.png"]:
            assert len(sums[f"{seq}/{name}"]) == 64
    with pytest.raises(DeepMotionError, match="line 2"):
        read_sums("a" * 64 + "  x\nnot a sum\n", source="sums.txt")


def test_pinned_sums_match_the_shared_copy(ewap_root):
    for rel, digest in pinned_sha256().items():
        assert hashlib.sha256((ewap_root / rel).read_bytes()).hexdigest() == digest


def test_resolve_data_says_what_it_looked_for(monkeypatch, tmp_path):
    cache = tmp_path / "cache" / "ewap"
    monkeypatch.setattr(paths, "default_data_dir", lambda: cache)
    monkeypatch.delenv(paths.ENV_VAR, raising=False)
    with pytest.raises(DeepMotionError) as err:
        paths.resolve_data(None)
    message = str(err.value)
    assert "$DEEPMOTION_DATA (not set)" in message and str(cache) in message
    assert "deepmotion data download" in message
    monkeypatch.setenv(paths.ENV_VAR, str(tmp_path / "nowhere"))
    with pytest.raises(DeepMotionError, match="not a folder"):
        paths.resolve_data(None)
    cache.mkdir(parents=True)
    (cache / "seq_x").mkdir()
    assert paths.resolve_data(None) == [cache]
