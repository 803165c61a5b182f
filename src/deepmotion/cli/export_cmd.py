"""``deepmotion export``: a checkpoint's network as an ONNX model (recurrent state explicit)."""

from __future__ import annotations

import argparse
import textwrap
from pathlib import Path

from deepmotion.errors import DeepMotionError
from deepmotion.io import output_file
from deepmotion.models.onnx_interface import interface_text


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export",
        help="export a trained network to ONNX",
        description=textwrap.fill(
            "Write a checkpoint's network as ONNX (needs the onnx extra: pip install "
            "'deepmotion[onnx]'; docs/using.md, section 3).",
            79,
        )
        + "\n\n"
        + interface_text(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--checkpoint", required=True, help="a deepmotion checkpoint (.pt)")
    p.add_argument("--onnx", required=True, help="the ONNX file to write (.onnx)")
    p.add_argument(
        "--opset",
        type=int,
        default=None,
        help="ONNX opset, one the installed exporter writes (7 to 20 with torch 2.13; default 17; deepmotion_plus: 13 or later)",
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing --onnx file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        import onnx  # noqa: F401
    except ImportError:
        raise DeepMotionError(
            "exporting needs the onnx package: pip install 'deepmotion[onnx]'"
        ) from None
    from deepmotion.models.onnx_export import OPSET, check_opset, export_checkpoint, read_metadata

    opset = check_opset(OPSET if args.opset is None else args.opset)
    if Path(args.onnx).suffix.lower() != ".onnx":
        raise DeepMotionError("give an output path ending in .onnx", file=args.onnx)
    with output_file(args.onnx, overwrite=args.overwrite, what="--onnx") as path:
        out = export_checkpoint(args.checkpoint, path, opset=opset)
    meta = read_metadata(out)
    state = f", recurrent state {meta['hidden_shape']}" if meta["recurrent"] else ""
    print(f"wrote {out} ({meta['method']}{state})")
    return 0
