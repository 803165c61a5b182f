"""Download the ETH BIWI sequences (EWAP layout) from the official archive, safely and verified.

``download_ewap(dest)`` fetches ``ewap_dataset_full.tgz`` (it also holds the videos, several
hundred megabytes), extracts ONLY the annotation and map files of ``seq_eth`` and ``seq_hotel``
and checks each one against the SHA-256 sums pinned in ``ewap_sha256.txt`` (those of the copy
the project was developed on). The archive is distrusted: any member with an absolute path, a
``..`` component, a link, a device or a fifo makes the whole archive refused, and files are
written by this module (never by ``tarfile.extract``), only under a temporary folder beside
``dest`` that is renamed into place once everything has verified. A failed download leaves no
``dest`` behind, and no folder it created.

Everything is bounded: the download (``max_download_bytes``, 1 GiB by default: refused at once
when the server announces more, stopped as soon as the body passes it), every wanted file
(``max_member_bytes``, 16 MiB: the real files are under 1.2 MB; the tar header's size is checked
before a byte is written, and copying stops past the cap) and the archive's contents
(:data:`MAX_ARCHIVE_MEMBERS` members, :data:`MAX_ARCHIVE_BYTES` bytes in all). Each file is
hashed while it is written.

Interrupted downloads: the work folder ``.DEST.download.*`` holds a marker file
(:data:`WORK_MARKER`, written the moment the folder is made) and a lock file locked for the
whole download (and one download at a time writes a destination, :data:`DEST_LOCK_SUFFIX`); a
later download removes every work folder that holds the marker and whose lock nobody holds,
i.e. those of downloads that died (kill -9 included). A folder of that name without the marker
is never touched: a name alone does not make a folder the tool's. The command line turns SIGTERM into an exception, so a terminated
download removes its own work folder at once.
"""

from __future__ import annotations

import hashlib
import http.client
import os
import shutil
import tarfile
import tempfile
import urllib.error
import urllib.request
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from pathlib import Path, PurePosixPath
from typing import IO

from deepmotion.data.paths import default_data_dir
from deepmotion.errors import DeepMotionError
from deepmotion.io import file_sha256, output_dir
from deepmotion.locking import is_locked, release, try_lock

DEFAULT_URL = "https://data.vision.ee.ethz.ch/cvl/aem/ewap_dataset_full.tgz"
PINNED_SUMS_FILE = "ewap_sha256.txt"
CHUNK_BYTES = 1 << 20
MIB = 1 << 20
# The largest download accepted by default (the official archive, videos included, is smaller).
DEFAULT_MAX_DOWNLOAD_BYTES = 1 << 30
# The largest extracted file accepted by default (the 14 real files are under 1.2 MB each).
DEFAULT_MAX_MEMBER_BYTES = 16 * MIB
# Bounds on what the archive may hold (members, and bytes of all members together).
MAX_ARCHIVE_MEMBERS = 100_000
MAX_ARCHIVE_BYTES = 16 << 30
# Work folders beside the destination: ".DEST.download.XXXX/", each with a held lock file.
WORK_INFIX = ".download."
WORK_LOCK = "download.lock"
# The marker every work folder gets the moment it is made: only a folder holding this file
# with exactly this text is ever removed as a dead download's (never a folder by its name).
WORK_MARKER = "deepmotion-download-work"
WORK_MARKER_TEXT = "a work folder of deepmotion data download; removed when the download ends\n"
# The lock file one download of a destination holds beside it: ".DEST.download-lock".
DEST_LOCK_SUFFIX = ".download-lock"


def read_sums(text: str, *, source: str = PINNED_SUMS_FILE) -> dict[str, str]:
    """Parse ``sha256sum`` output (``HEX  relative/path`` per line) into {path: hex}."""
    sums: dict[str, str] = {}
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        parts = line.split()
        digest = parts[0].lower()
        if len(parts) != 2 or len(digest) != 64 or any(c not in "0123456789abcdef" for c in digest):
            raise DeepMotionError("expected 'SHA256HEX  relative/path'", file=source, line=lineno)
        sums[parts[1].lstrip("*")] = digest
    if not sums:
        raise DeepMotionError("no checksums listed", file=source)
    return sums


def pinned_sha256() -> dict[str, str]:
    """The pinned sums {``seq_eth/obsmat.txt``: hex, ...} shipped with the package."""
    text = resources.files("deepmotion.data").joinpath(PINNED_SUMS_FILE).read_text("utf-8")
    return read_sums(text)


@dataclass(frozen=True)
class DownloadResult:
    """Where the scenes landed and which files differed from the pinned sums (if allowed)."""

    dest: Path
    files: tuple[str, ...]
    mismatched: tuple[str, ...]
    already_present: bool = False


# ---------------------------------------------------------------------------- archive safety
def _member_parts(member: tarfile.TarInfo, archive: str) -> tuple[str, ...]:
    """The member's path components, or an error if the member could write outside a folder."""
    name = member.name
    pure = PurePosixPath(name.replace("\\", "/"))
    if name.startswith(("/", "\\")) or pure.is_absolute() or (len(name) > 1 and name[1] == ":"):
        raise DeepMotionError(
            f"refusing archive member with an absolute path: {name!r}", file=archive
        )
    parts = tuple(p for p in pure.parts if p not in ("", "."))
    if ".." in parts:
        raise DeepMotionError(
            f"refusing archive member that climbs out with '..': {name!r}", file=archive
        )
    if member.issym() or member.islnk():
        raise DeepMotionError(
            f"refusing archive member that is a link ({name!r} -> {member.linkname!r})",
            file=archive,
        )
    if not (member.isfile() or member.isdir()):
        raise DeepMotionError(
            f"refusing archive member that is a device, fifo or other special file: {name!r}",
            file=archive,
        )
    return parts


def plan_extraction(
    members: list[tarfile.TarInfo], wanted: set[str], *, archive: str = "archive"
) -> dict[str, tarfile.TarInfo]:
    """Map each wanted relative path (``seq_eth/H.txt``) to its archive member.

    Every member is checked for safety first (one unsafe member refuses the archive). A wanted
    file may sit at the archive's top level or under exactly one leading folder (the official
    archive's ``ewap_dataset/``); all wanted files must use the same leading folder, each must
    appear once, and none may be missing.
    """
    found: dict[str, list[tuple[str, tarfile.TarInfo]]] = {}
    for member in members:
        parts = _member_parts(member, archive)
        if not member.isfile() or not parts:
            continue
        for prefix_len in (0, 1):
            rel = "/".join(parts[prefix_len:])
            if rel in wanted:
                found.setdefault(rel, []).append(("/".join(parts[:prefix_len]), member))
    missing = sorted(wanted - found.keys())
    if missing:
        raise DeepMotionError(
            f"the archive lacks {len(missing)} expected file(s): {', '.join(missing)}; "
            "is this the EWAP archive (ewap_dataset_full.tgz)?",
            file=archive,
        )
    prefixes = {prefix for hits in found.values() for prefix, _ in hits}
    if len(prefixes) != 1:
        # Resolve to the one leading folder that holds every wanted file, if there is one.
        complete = [p for p in prefixes if all(any(h[0] == p for h in found[w]) for w in wanted)]
        if len(complete) != 1:
            raise DeepMotionError(
                f"the archive holds the expected files under several folders {sorted(prefixes)}; "
                "cannot tell which copy to use",
                file=archive,
            )
        prefixes = set(complete)
    prefix = prefixes.pop()
    plan = {}
    for rel, hits in found.items():
        chosen = [m for p, m in hits if p == prefix]
        if len(chosen) != 1:
            raise DeepMotionError(f"the archive holds {rel} {len(chosen)} times", file=archive)
        plan[rel] = chosen[0]
    return plan


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return text or type(err).__name__


def _members(tar: tarfile.TarFile, source: str) -> list[tarfile.TarInfo]:
    """Every member of the archive, within :data:`MAX_ARCHIVE_MEMBERS` and
    :data:`MAX_ARCHIVE_BYTES` (a gzip bomb is refused, not decompressed to the end)."""
    members, total = [], 0
    for member in tar:
        members.append(member)
        total += max(member.size, 0)
        if len(members) > MAX_ARCHIVE_MEMBERS or total > MAX_ARCHIVE_BYTES:
            raise DeepMotionError(
                f"refusing an archive of more than {MAX_ARCHIVE_MEMBERS:,} members or "
                f"{MAX_ARCHIVE_BYTES / 2**30:g} GiB of contents",
                file=source,
            )
    return members


def _copy_hashed(source: IO[bytes], target: Path, cap: int, name: str, archive: str) -> str:
    """Copy a member's data to ``target`` (a new file), stopping past ``cap`` bytes; its
    SHA-256."""
    digest = hashlib.sha256()
    written = 0
    with source, open(target, "xb") as fh:
        for chunk in iter(lambda: source.read(CHUNK_BYTES), b""):
            written += len(chunk)
            if written > cap:
                raise DeepMotionError(
                    f"refusing archive member {name!r}: more than the {cap:,}-byte cap per file",
                    file=archive,
                )
            digest.update(chunk)
            fh.write(chunk)
    return digest.hexdigest()


def extract_files(
    archive_path: str | Path,
    out_dir: str | Path,
    wanted: set[str],
    *,
    source: str | None = None,
    max_member_bytes: int = DEFAULT_MAX_MEMBER_BYTES,
) -> dict[str, str]:
    """Extract the ``wanted`` relative paths of a (gzipped) tar archive into ``out_dir``; the
    SHA-256 of each, computed while it is written.

    Only regular files are written, by this function, at ``out_dir / relative path``; a
    wanted member whose tar header says it is larger than ``max_member_bytes`` refuses the
    archive before anything is written. Errors name ``source`` (the URL or file the user
    gave; default: the archive's path).
    """
    archive = str(archive_path)
    source = source or archive
    out_dir = Path(out_dir)
    try:
        with tarfile.open(archive, mode="r:*") as tar:
            plan = plan_extraction(_members(tar, source), wanted, archive=source)
            for member in plan.values():
                if member.size > max_member_bytes:
                    raise DeepMotionError(
                        f"refusing archive member {member.name!r}: {member.size:,} bytes, more "
                        f"than the {max_member_bytes:,}-byte cap per file (the real files are "
                        "under 1.2 MB)",
                        file=source,
                    )
            digests = {}
            for rel, member in sorted(plan.items()):
                target = out_dir.joinpath(*rel.split("/"))
                target.parent.mkdir(parents=True, exist_ok=True)
                data = tar.extractfile(member)
                if data is None:  # pragma: no cover - isfile() members always have data
                    raise DeepMotionError(f"cannot read {member.name!r}", file=source)
                digests[rel] = _copy_hashed(data, target, max_member_bytes, member.name, source)
    except (tarfile.TarError, EOFError, OSError, ValueError) as err:
        raise DeepMotionError(
            f"could not read or extract the archive ({_one_line(err)})", file=source
        ) from None
    return digests


def verify(folder: Path, sums: Mapping[str, str]) -> list[tuple[str, str, str]]:
    """(relative path, expected, actual) for every file whose SHA-256 differs from ``sums``."""
    bad = []
    for rel, expected in sorted(sums.items()):
        actual = file_sha256(folder.joinpath(*rel.split("/")))
        if actual != expected:
            bad.append((rel, expected, actual))
    return bad


# ---------------------------------------------------------------------------- download
def fetch(
    url: str,
    out_path: Path,
    *,
    progress: bool = True,
    timeout_s: float = 60.0,
    max_bytes: int = DEFAULT_MAX_DOWNLOAD_BYTES,
) -> int:
    """Stream ``url`` into ``out_path`` with a tqdm progress bar (on stderr); the bytes
    written. More than ``max_bytes`` is an error: at once when the server announces it
    (Content-Length), else as soon as the body passes it (nothing more is read)."""
    from tqdm import tqdm

    def too_big(what: str) -> DeepMotionError:
        return DeepMotionError(
            f"{what}, more than the {max_bytes / MIB:g} MiB download cap; pass a larger "
            "--max-download-mb if this is really the archive you want",
            file=url,
        )

    written = 0
    try:
        with urllib.request.urlopen(url, timeout=timeout_s) as response:
            total = response.headers.get("Content-Length")
            announced = int(total) if total and total.strip().isdigit() else None
            if announced is not None and announced > max_bytes:
                raise too_big(f"the server announces {announced:,} bytes")
            with (
                open(out_path, "wb") as fh,
                tqdm(
                    total=announced,
                    unit="B",
                    unit_scale=True,
                    unit_divisor=1024,
                    desc=Path(url).name or "download",
                    disable=not progress,
                ) as bar,
            ):
                while chunk := response.read(min(CHUNK_BYTES, max_bytes + 1 - written)):
                    written += len(chunk)
                    if written > max_bytes:
                        raise too_big(f"the body passed {max_bytes:,} bytes (stopped there)")
                    fh.write(chunk)
                    bar.update(len(chunk))
    except DeepMotionError:
        raise
    except (urllib.error.URLError, http.client.HTTPException, OSError, ValueError) as err:
        raise DeepMotionError(
            f"could not download {url} ({_one_line(err)}); check the address and your "
            "connection, or download the archive yourself and pass its file:// URL with --url"
        ) from None
    return written


def _dest_state(dest: Path, sums: Mapping[str, str]) -> bool:
    """True if ``dest`` already holds a verified copy; error if it holds anything else."""
    if not dest.exists():
        return False
    if not dest.is_dir():
        raise DeepMotionError("exists and is not a folder; choose another --dest", file=dest)
    if not any(dest.iterdir()):
        return False
    complete = all(dest.joinpath(*rel.split("/")).is_file() for rel in sums)
    if complete and not verify(dest, sums):
        return True
    raise DeepMotionError(
        "exists and is not empty (and not a verified copy of the data); nothing was changed. "
        "Remove it yourself or choose another --dest",
        file=dest,
    )


def _made_by_a_download(folder: Path) -> bool:
    """True if ``folder`` (not a link) holds the work-folder marker (a regular file, not a
    link) with exactly its text: a folder this module made, not one that only has the name."""
    marker = folder / WORK_MARKER
    if folder.is_symlink() or not folder.is_dir() or marker.is_symlink() or not marker.is_file():
        return False
    try:
        with open(marker, "rb") as fh:
            return fh.read(len(WORK_MARKER_TEXT) + 1) == WORK_MARKER_TEXT.encode()
    except OSError:
        return False


def work_dirs(dest: Path) -> list[Path]:
    """The work folders of downloads into ``dest`` (live or dead) beside it: folders named
    ``.DEST.download.*`` that hold the marker :data:`WORK_MARKER`; anything else of that name
    is the user's and is left alone."""
    prefix = f".{dest.name}{WORK_INFIX}"
    return sorted(
        p for p in dest.parent.iterdir() if p.name.startswith(prefix) and _made_by_a_download(p)
    )


def remove_stale_work_dirs(dest: Path) -> list[Path]:
    """Remove the work folders of earlier downloads into ``dest`` that died (marked as made
    by a download, their lock file missing or held by nobody); keep live ones and every folder
    without the marker. The folders removed."""
    removed = []
    for work in work_dirs(dest):
        if not is_locked(work / WORK_LOCK):
            shutil.rmtree(work, ignore_errors=True)
            removed.append(work)
    return removed


@contextmanager
def _dest_lock(dest: Path) -> Iterator[None]:
    """Hold the lock file ``.DEST.download-lock`` beside ``dest``: one download at a time
    writes a destination (and removes stale work folders only while it holds this lock)."""
    path = dest.parent / f".{dest.name}{DEST_LOCK_SUFFIX}"
    try:
        fd = try_lock(path)
    except OSError as err:
        raise DeepMotionError(
            f"cannot create a lock file beside it ({err.strerror or err}); choose another --dest",
            file=dest,
        ) from None
    if fd is None:
        raise DeepMotionError(
            "another deepmotion download is writing this destination; wait for it to finish",
            file=dest,
        )
    try:
        yield
    finally:
        release(fd, path)


@contextmanager
def _work_dir(dest: Path) -> Iterator[Path]:
    """A new work folder beside ``dest``, locked for the block and removed after it."""
    work = Path(tempfile.mkdtemp(dir=dest.parent, prefix=f".{dest.name}{WORK_INFIX}"))
    lock_path = work / WORK_LOCK
    fd = None
    try:
        (work / WORK_MARKER).write_text(WORK_MARKER_TEXT)
        fd = try_lock(lock_path)
        yield work
    finally:
        if fd is not None:
            release(fd, lock_path)
        shutil.rmtree(work, ignore_errors=True)


def download_ewap(
    dest: str | Path | None = None,
    *,
    url: str = DEFAULT_URL,
    sums: Mapping[str, str] | None = None,
    allow_checksum_mismatch: bool = False,
    progress: bool = True,
    max_download_bytes: int = DEFAULT_MAX_DOWNLOAD_BYTES,
    max_member_bytes: int = DEFAULT_MAX_MEMBER_BYTES,
) -> DownloadResult:
    """Download, extract and verify the scenes into ``dest`` (default: the user cache).

    ``sums`` ({relative path: SHA-256 hex}) decides which files are extracted and what they must
    hash to; it defaults to the pinned sums. A mismatch raises an error naming the file and both
    sums, unless ``allow_checksum_mismatch`` (then the mismatches are listed in the result).
    If ``dest`` already holds a verified copy nothing is downloaded. ``max_download_bytes`` and
    ``max_member_bytes`` bound the download and each extracted file (see the module doc). The
    folder beside ``dest`` is created and checked for writing before anything is fetched.
    """
    dest = Path(dest) if dest is not None else default_data_dir()
    sums = dict(sums if sums is not None else pinned_sha256())
    if max_download_bytes < 1 or max_member_bytes < 1:
        raise DeepMotionError("the download and per-file caps must be at least 1 byte")
    if _dest_state(dest, sums):
        return DownloadResult(dest, tuple(sorted(sums)), (), already_present=True)
    with output_dir(dest.parent, what="--dest"), _dest_lock(dest):
        bad = _download_locked(
            dest,
            url,
            sums,
            progress=progress,
            max_download_bytes=max_download_bytes,
            max_member_bytes=max_member_bytes,
            allow_checksum_mismatch=allow_checksum_mismatch,
        )
    return DownloadResult(dest, tuple(sorted(sums)), tuple(rel for rel, _, _ in bad))


def _download_locked(
    dest: Path,
    url: str,
    sums: dict[str, str],
    *,
    progress: bool,
    max_download_bytes: int,
    max_member_bytes: int,
    allow_checksum_mismatch: bool,
) -> list[tuple[str, str, str]]:
    """The download proper, with the destination's lock held; the mismatched files."""
    if _dest_state(dest, sums):  # another download may have finished meanwhile
        return []
    remove_stale_work_dirs(dest)
    with _work_dir(dest) as work:
        archive = work / "archive.tgz"
        fetch(url, archive, progress=progress, max_bytes=max_download_bytes)
        staging = work / "extracted"
        staging.mkdir()
        digests = extract_files(
            archive, staging, set(sums), source=url, max_member_bytes=max_member_bytes
        )
        archive.unlink()
        bad = [(rel, sums[rel], digests[rel]) for rel in sorted(sums) if digests[rel] != sums[rel]]
        if bad and not allow_checksum_mismatch:
            lines = "; ".join(f"{rel}: expected sha256 {exp}, got {act}" for rel, exp, act in bad)
            raise DeepMotionError(
                f"{len(bad)} file(s) differ from the pinned checksums: {lines} (archive {url}). "
                "If you know your copy differs, pass --allow-checksum-mismatch"
            )
        if dest.exists():
            dest.rmdir()  # empty (checked above)
        os.replace(staging, dest)
    return bad
