"""``deepmotion data download`` is bounded (download, each file, the archive), cleans up after
itself when terminated and after earlier downloads that were killed, and names what the user
gave in its errors. Servers on 127.0.0.1 serve bytes built here."""

from __future__ import annotations

import fcntl
import hashlib
import http.server
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from deepmotion.cli.main import main
from deepmotion.data import download
from deepmotion.data.download import download_ewap
from deepmotion.errors import DeepMotionError
from tests.data.test_download import FILES, SUMS, _listing, make_tgz

CHUNK = 64 * 1024


class Server:
    """An HTTP server on 127.0.0.1 whose GET handler is ``respond(handler, server)``."""

    def __init__(self, respond: Callable[[http.server.BaseHTTPRequestHandler, Server], None]):
        self.requests = 0
        self.sent = 0
        self.finished = threading.Event()
        self.stop = threading.Event()
        outer = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                outer.requests += 1
                try:
                    respond(self, outer)
                except (BrokenPipeError, ConnectionResetError):
                    pass  # the client hung up
                finally:
                    outer.finished.set()

            def log_message(self, *args: object) -> None:
                pass

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/ewap.tgz"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def send(self, handler: http.server.BaseHTTPRequestHandler, data: bytes) -> None:
        handler.wfile.write(data)
        self.sent += len(data)

    def close(self) -> None:
        self.stop.set()
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def serve() -> Iterator[Callable[..., Server]]:
    servers: list[Server] = []

    def start(respond) -> Server:
        servers.append(Server(respond))
        return servers[-1]

    yield start
    for server in servers:
        server.close()


def _bytes_of(data: bytes):
    def respond(handler, server: Server) -> None:
        handler.send_response(200)
        handler.send_header("Content-Length", str(len(data)))
        handler.end_headers()
        server.send(handler, data)

    return respond


def _endless(total: int, *, announce: int | None = None, pause_s: float = 0.0):
    """A body of ``total`` zero bytes (announced as ``announce`` if given), sent in chunks."""

    def respond(handler, server: Server) -> None:
        handler.send_response(200)
        if announce is not None:
            handler.send_header("Content-Length", str(announce))
        handler.end_headers()
        while server.sent < total and not server.stop.is_set():
            server.send(handler, b"\0" * CHUNK)
            if pause_s:
                time.sleep(pause_s)

    return respond


def _archive(tmp_path: Path, files: dict[str, bytes] = FILES, **kw) -> bytes:
    return make_tgz(tmp_path / "built.tgz", files=files, **kw).read_bytes()


def _no_work_left(folder: Path) -> None:
    assert not [p for p in folder.rglob("*") if ".download" in p.name], _listing(folder)


# ----------------------------------------------------------------------------- size bounds
def test_a_wanted_member_above_the_cap_is_refused_before_anything_is_written(
    serve, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    big = dict(FILES, **{"seq_eth/obsmat.txt": b"1 1 0 0 0 0 0 0\n" * 4096})  # 64 KiB
    sums = {rel: hashlib.sha256(data).hexdigest() for rel, data in big.items()}
    server = serve(_bytes_of(_archive(tmp_path, big)))
    copied = []
    monkeypatch.setattr(download, "_copy_hashed", lambda *a, **k: copied.append(a) or "")
    dest = tmp_path / "cache" / "dest"
    with pytest.raises(DeepMotionError, match="cap per file") as err:
        download_ewap(dest, url=server.url, sums=sums, progress=False, max_member_bytes=16384)
    assert "seq_eth/obsmat.txt" in str(err.value) and "65,536 bytes" in str(err.value)
    assert err.value.file == server.url and not copied
    assert not (tmp_path / "cache").exists()


def test_only_wanted_members_are_capped(serve, tmp_path: Path) -> None:
    server = serve(_bytes_of(_archive(tmp_path, extra=[("ewap_dataset/big.avi", b"\1" * 65536)])))
    dest = tmp_path / "dest"
    download_ewap(dest, url=server.url, sums=SUMS, progress=False, max_member_bytes=16384)
    assert (dest / "seq_eth" / "H.txt").read_bytes() == FILES["seq_eth/H.txt"]


def test_a_content_length_above_the_cap_is_refused_at_once(serve, tmp_path: Path) -> None:
    server = serve(_endless(0, announce=10 << 30, pause_s=0.0))
    start = time.perf_counter()
    with pytest.raises(DeepMotionError, match="--max-download-mb") as err:
        download_ewap(tmp_path / "dest", url=server.url, sums=SUMS, max_download_bytes=1 << 20)
    assert time.perf_counter() - start < 5.0
    assert "announces 10,737,418,240 bytes" in str(err.value) and err.value.file == server.url
    _no_work_left(tmp_path)


def test_an_endless_body_is_cut_off_at_the_cap(serve, tmp_path: Path) -> None:
    server = serve(_endless(256 << 20))  # 256 MiB, no Content-Length: far more than the cap
    with pytest.raises(DeepMotionError, match="download cap"):
        download_ewap(tmp_path / "dest", url=server.url, sums=SUMS, max_download_bytes=1 << 20)
    assert server.finished.wait(20)
    assert server.sent < 48 << 20, server.sent  # the cap plus what the sockets buffered
    _no_work_left(tmp_path)


def test_cli_max_download_mb_bounds_the_download(
    serve, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    server = serve(_bytes_of(os.urandom(3 << 20)))
    argv = ["data", "download", "--dest", str(tmp_path / "d"), "--url", server.url, "--quiet"]
    assert main([*argv, "--max-download-mb", "1"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "1 MiB download cap" in err and "--max-download-mb" in err
    assert main([*argv, "--max-download-mb", "0"]) == 1
    assert "--max-download-mb must be > 0" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


# ----------------------------------------------------------------------------- interrupted
def _start_cli_download(url: str, dest: Path) -> subprocess.Popen:
    argv = ["data", "download", "--dest", str(dest), "--url", url, "--quiet"]
    return subprocess.Popen(
        [sys.executable, "-m", "deepmotion.cli.main", *argv],
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_partial_archive(dest: Path, proc: subprocess.Popen) -> Path:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        for archive in dest.parent.glob(f".{dest.name}.download.*/archive.tgz"):
            if archive.stat().st_size > 0:
                return archive.parent
        assert proc.poll() is None, proc.communicate()[1]
        time.sleep(0.05)
    raise AssertionError("the download never started writing")


@pytest.mark.slow
def test_a_terminated_download_removes_its_work_folder(serve, tmp_path: Path) -> None:
    server = serve(_endless(1 << 30, announce=100 << 20, pause_s=0.02))
    dest = tmp_path / "cache" / "ewap"
    proc = _start_cli_download(server.url, dest)
    try:
        _wait_for_partial_archive(dest, proc)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM
    assert err.strip() == "deepmotion: terminated"
    assert not (tmp_path / "cache").exists()  # no work folder, no lock, no dest, no parent


@pytest.mark.slow
def test_a_later_download_removes_the_work_folders_of_killed_ones(serve, tmp_path: Path) -> None:
    slow = serve(_endless(1 << 30, announce=100 << 20, pause_s=0.02))
    dest = tmp_path / "cache" / "ewap"
    proc = _start_cli_download(slow.url, dest)
    try:
        killed = _wait_for_partial_archive(dest, proc)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
    assert (killed / "archive.tgz").stat().st_size > 0  # kill -9 ran no clean-up
    no_lock = dest.parent / f".{dest.name}.download.nolock"  # made, then killed before locking
    no_lock.mkdir()
    (no_lock / download.WORK_MARKER).write_text(download.WORK_MARKER_TEXT)
    live = dest.parent / f".{dest.name}.download.live"
    live.mkdir()
    fd = os.open(live / "download.lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # a download still running
    try:
        good = serve(_bytes_of(_archive(tmp_path)))
        download_ewap(dest, url=good.url, sums=SUMS, progress=False)
        assert not killed.exists() and not no_lock.exists()
        assert live.exists()
    finally:
        os.close(fd)
    assert sorted(p.name for p in dest.parent.iterdir()) == [live.name, "ewap"]


def test_a_folder_named_like_a_work_folder_but_not_made_by_the_tool_is_never_removed(
    serve, tmp_path: Path
) -> None:
    dest = tmp_path / "x" / "t"
    dest.parent.mkdir()
    mine = dest.parent / ".t.download.mine"  # the user's, no lock file, no marker
    mine.mkdir()
    (mine / "notes.txt").write_text("keep\n")
    forged = dest.parent / ".t.download.forged"  # a marker of other contents is not ours
    forged.mkdir()
    (forged / download.WORK_MARKER).write_text("my own file\n")
    linked = dest.parent / ".t.download.link"  # a link to a folder is never followed
    linked.symlink_to(mine)
    server = serve(_bytes_of(_archive(tmp_path)))
    download_ewap(dest, url=server.url, sums=SUMS, progress=False)
    assert (mine / "notes.txt").read_text() == "keep\n"
    assert (forged / download.WORK_MARKER).read_text() == "my own file\n"
    assert linked.is_symlink()
    assert sorted(p.name for p in dest.parent.iterdir()) == sorted(
        [mine.name, forged.name, linked.name, "t"]
    )


def test_one_download_at_a_time_writes_a_destination(serve, tmp_path: Path) -> None:
    dest = tmp_path / "ewap"
    fd = os.open(tmp_path / ".ewap.download-lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    try:
        server = serve(_bytes_of(_archive(tmp_path)))
        with pytest.raises(DeepMotionError, match="another deepmotion download") as err:
            download_ewap(dest, url=server.url, sums=SUMS, progress=False)
    finally:
        os.close(fd)
    assert err.value.file == str(dest) and server.requests == 0


# ----------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "data",
    [b"not an archive", b"\x1f\x8b\x08\x00" + b"\0" * 40],
    ids=["junk", "truncated-gzip"],
)
@pytest.mark.slow
def test_archive_errors_name_the_url_not_a_temporary_file(serve, tmp_path: Path, data) -> None:
    server = serve(_bytes_of(data))
    with pytest.raises(DeepMotionError, match="archive") as err:
        download_ewap(tmp_path / "d", url=server.url, sums=SUMS, progress=False)
    message = str(err.value)
    assert server.url in message and ".download." not in message and "\n" not in message


def test_unsafe_member_errors_name_the_url(serve, tmp_path: Path) -> None:
    server = serve(_bytes_of(_archive(tmp_path, extra=[("ewap_dataset/../evil", b"x")])))
    with pytest.raises(DeepMotionError, match=r"'\.\.'") as err:
        download_ewap(tmp_path / "d", url=server.url, sums=SUMS, progress=False)
    assert err.value.file == server.url


def test_a_failed_download_leaves_no_folder_it_created(serve, tmp_path: Path) -> None:
    server = serve(_bytes_of(b"junk"))
    dest = tmp_path / "new" / "a" / "b" / "ewap"
    with pytest.raises(DeepMotionError):
        download_ewap(dest, url=server.url, sums=SUMS, progress=False)
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("kind", ["under_a_file", "read_only"])
@pytest.mark.slow
def test_a_dest_that_cannot_be_written_is_one_error_before_downloading(
    serve, tmp_path: Path, capsys: pytest.CaptureFixture, kind: str
) -> None:
    server = serve(_bytes_of(_archive(tmp_path)))
    if kind == "under_a_file":
        (tmp_path / "a_file").write_text("mine\n")
        dest = tmp_path / "a_file" / "ewap"
    else:
        dest = Path("/sys/deepmotion-test-dest/ewap")
        if os.access("/sys", os.W_OK) and _sys_accepts_folders():
            pytest.skip("/sys accepts new folders here")
    argv = ["data", "download", "--dest", str(dest), "--url", server.url, "--quiet"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and str(dest.parent) in err, err
    assert server.requests == 0


def _sys_accepts_folders() -> bool:
    probe = Path("/sys/deepmotion-test-probe")
    try:
        probe.mkdir()
    except OSError:
        return False
    probe.rmdir()
    return True
