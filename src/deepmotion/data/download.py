"""Download the ETH BIWI sequences (EWAP layout) from the official archive, safely and verified.

``download_ewap(dest)`` fetches ``ewap_dataset_full.tgz`` (it also holds the videos, several
hundred megabytes), extracts ONLY the annotation and map files of ``seq_eth`` and ``seq_hotel``
and checks each one against the SHA-256 sums pinned in ``ewap_sha256.txt`` (those of the copy
the project was developed on). The archive is distrusted: any member with an absolute path, a
``..`` component, a link, a device or a fifo makes the whole archive refused, and files are
written by this module (never by ``tarfile.extract``), only under a temporary folder beside
``dest`` that is renamed into place once everything has verified. A failed download leaves no
``dest`` behind.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tarfile
import tempfile
import urllib.error
import urllib.request
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path, PurePosixPath

from deepmotion.data.paths import default_data_dir
from deepmotion.errors import DeepMotionError

DEFAULT_URL = "https://data.vision.ee.ethz.ch/cvl/aem/ewap_dataset_full.tgz"
PINNED_SUMS_FILE = "ewap_sha256.txt"
CHUNK_BYTES = 1 << 20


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


def sha256_file(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(CHUNK_BYTES), b""):
            digest.update(chunk)
    return digest.hexdigest()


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


def extract_files(archive_path: str | Path, out_dir: str | Path, wanted: set[str]) -> list[Path]:
    """Extract the ``wanted`` relative paths of a (gzipped) tar archive into ``out_dir``.

    Only regular files are written, by this function, at ``out_dir / relative path``.
    """
    archive = str(archive_path)
    out_dir = Path(out_dir)
    try:
        with tarfile.open(archive, mode="r:*") as tar:
            plan = plan_extraction(tar.getmembers(), wanted, archive=archive)
            written = []
            for rel, member in sorted(plan.items()):
                target = out_dir.joinpath(*rel.split("/"))
                target.parent.mkdir(parents=True, exist_ok=True)
                source = tar.extractfile(member)
                if source is None:  # pragma: no cover - isfile() members always have data
                    raise DeepMotionError(f"cannot read {member.name!r}", file=archive)
                with source, open(target, "xb") as fh:
                    shutil.copyfileobj(source, fh, CHUNK_BYTES)
                written.append(target)
    except (tarfile.TarError, EOFError, OSError) as err:
        raise DeepMotionError(
            f"could not read or extract the archive ({err})", file=archive
        ) from err
    return written


def verify(folder: Path, sums: Mapping[str, str]) -> list[tuple[str, str, str]]:
    """(relative path, expected, actual) for every file whose SHA-256 differs from ``sums``."""
    bad = []
    for rel, expected in sorted(sums.items()):
        actual = sha256_file(folder.joinpath(*rel.split("/")))
        if actual != expected:
            bad.append((rel, expected, actual))
    return bad


# ---------------------------------------------------------------------------- download
def fetch(url: str, out_path: Path, *, progress: bool = True, timeout_s: float = 60.0) -> None:
    """Stream ``url`` into ``out_path`` with a tqdm progress bar (on stderr)."""
    from tqdm import tqdm

    try:
        with urllib.request.urlopen(url, timeout=timeout_s) as response:
            total = response.headers.get("Content-Length")
            with (
                open(out_path, "wb") as fh,
                tqdm(
                    total=int(total) if total and total.isdigit() else None,
                    unit="B",
                    unit_scale=True,
                    unit_divisor=1024,
                    desc=Path(url).name or "download",
                    disable=not progress,
                ) as bar,
            ):
                for chunk in iter(lambda: response.read(CHUNK_BYTES), b""):
                    fh.write(chunk)
                    bar.update(len(chunk))
    except (urllib.error.URLError, OSError, ValueError) as err:
        raise DeepMotionError(
            f"could not download {url} ({err}); check the address and your connection, or "
            "download the archive yourself and pass its file:// URL with --url"
        ) from err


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


def download_ewap(
    dest: str | Path | None = None,
    *,
    url: str = DEFAULT_URL,
    sums: Mapping[str, str] | None = None,
    allow_checksum_mismatch: bool = False,
    progress: bool = True,
) -> DownloadResult:
    """Download, extract and verify the scenes into ``dest`` (default: the user cache).

    ``sums`` ({relative path: SHA-256 hex}) decides which files are extracted and what they must
    hash to; it defaults to the pinned sums. A mismatch raises an error naming the file and both
    sums, unless ``allow_checksum_mismatch`` (then the mismatches are listed in the result).
    If ``dest`` already holds a verified copy nothing is downloaded.
    """
    dest = Path(dest) if dest is not None else default_data_dir()
    sums = dict(sums if sums is not None else pinned_sha256())
    if _dest_state(dest, sums):
        return DownloadResult(dest, tuple(sorted(sums)), (), already_present=True)
    dest.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(dir=dest.parent, prefix=f".{dest.name}.download."))
    try:
        archive = work / "archive.tgz"
        fetch(url, archive, progress=progress)
        staging = work / "extracted"
        staging.mkdir()
        extract_files(archive, staging, set(sums))
        archive.unlink()
        bad = verify(staging, sums)
        if bad and not allow_checksum_mismatch:
            lines = "; ".join(f"{rel}: expected sha256 {exp}, got {act}" for rel, exp, act in bad)
            raise DeepMotionError(
                f"{len(bad)} file(s) differ from the pinned checksums: {lines}. If you know your "
                "copy differs, pass --allow-checksum-mismatch"
            )
        if dest.exists():
            dest.rmdir()  # empty (checked above)
        os.replace(staging, dest)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return DownloadResult(dest, tuple(sorted(sums)), tuple(rel for rel, _, _ in bad))
