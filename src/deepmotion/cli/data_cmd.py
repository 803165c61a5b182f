"""``deepmotion data check|synthetic|download``: inspect, generate or fetch scenes."""

from __future__ import annotations

import argparse
import json
import math

from deepmotion.data.download import DEFAULT_MAX_DOWNLOAD_BYTES, DEFAULT_URL, MIB, download_ewap
from deepmotion.data.paths import DATA_HELP, resolve_data
from deepmotion.errors import DeepMotionError

# The run functions import the scene loaders (numpy) themselves: --help imports only this.


def register(sub: argparse._SubParsersAction) -> None:
    data = sub.add_parser("data", help="check, download or generate scenes")
    data_sub = data.add_subparsers(dest="data_command", metavar="ACTION", required=True)

    check = data_sub.add_parser("check", help="load scenes and print their statistics")
    check.add_argument("folders", nargs="*", help=DATA_HELP)
    check.add_argument("--json", action="store_true", help="print JSON instead of a table")
    check.set_defaults(func=run_check)

    syn = data_sub.add_parser("synthetic", help="write the built-in synthetic scene")
    syn.add_argument("--out", required=True, help="folder to create (must not hold a scene)")
    syn.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the people's start times, lanes and speeds (default 0)",
    )
    syn.set_defaults(func=run_synthetic)

    dl = data_sub.add_parser(
        "download",
        help="fetch seq_eth and seq_hotel from the official archive and verify them",
        description="Download the ETH BIWI archive, extract only the annotation and map files of "
        "seq_eth and seq_hotel (safely), and check each against the pinned SHA-256 sums.",
    )
    dl.add_argument(
        "--dest",
        default=None,
        help="folder to create (default: the user cache, where --data looks)",
    )
    dl.add_argument("--url", default=DEFAULT_URL, help=f"archive URL (default: {DEFAULT_URL})")
    dl.add_argument(
        "--allow-checksum-mismatch",
        action="store_true",
        help="keep files whose SHA-256 differs from the pinned sums (listed as a warning)",
    )
    dl.add_argument(
        "--max-download-mb",
        type=float,
        default=DEFAULT_MAX_DOWNLOAD_BYTES / MIB,
        help="refuse a download larger than this many MiB (default "
        f"{DEFAULT_MAX_DOWNLOAD_BYTES // MIB}); each extracted file may have at most 16 MiB",
    )
    dl.add_argument("--quiet", action="store_true", help="no progress bar")
    dl.set_defaults(func=run_download)


def run_check(args: argparse.Namespace) -> int:
    from deepmotion.data.check import format_table, summarize
    from deepmotion.data.scene import load_scenes

    scenes = load_scenes(resolve_data(args.folders))
    rows = [summarize(s) for s in scenes]
    if args.json:
        print(json.dumps([r.as_dict() for r in rows], indent=2))
    else:
        print(format_table(rows))
    return 0


def run_synthetic(args: argparse.Namespace) -> int:
    from deepmotion.data.synthetic import write_synthetic_scene

    folder = write_synthetic_scene(args.out, seed=args.seed)
    print(f"wrote a synthetic scene to {folder}")
    return 0


def run_download(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.max_download_mb) and args.max_download_mb > 0):
        raise DeepMotionError(f"--max-download-mb must be > 0, got {args.max_download_mb}")
    result = download_ewap(
        args.dest,
        url=args.url,
        allow_checksum_mismatch=args.allow_checksum_mismatch,
        progress=not args.quiet,
        max_download_bytes=max(int(args.max_download_mb * MIB), 1),
    )
    if result.already_present:
        print(f"{result.dest} already holds a verified copy ({len(result.files)} files)")
        return 0
    for rel in result.mismatched:
        print(f"warning: {rel} differs from the pinned checksum (kept, as asked)")
    print(f"wrote {len(result.files)} files to {result.dest}")
    return 0
