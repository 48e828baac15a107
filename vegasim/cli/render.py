"""Render one view of a 3DGS PLY with the reference renderer.

``vegasim render scene.ply --cameras cameras.json --index 3 --out view`` writes
``view.npy`` (float32 H x W x 3, as blended, before any clipping or quantisation) and
``view.png`` (8-bit sRGB values, clipped to [0, 1] and rounded). The camera is entry
``--index`` of a 3DGS ``cameras.json``; the background defaults to black.
"""

from __future__ import annotations

import argparse
import io
import math
from pathlib import Path

from .. import outdir

HELP = "render one view of a PLY with the reference renderer (writes OUT.npy and OUT.png)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("ply", metavar="PLY", help="3DGS PLY file")
    p.add_argument("--cameras", required=True, help="3DGS cameras.json")
    p.add_argument("--index", type=int, default=0, help="camera entry to render")
    p.add_argument("--out", required=True, help="output path without extension")
    p.add_argument("--background", default="0,0,0", help="background RGB as r,g,b in [0, 1]")
    p.add_argument(
        "--backend", choices=["fast", "torch", "oracle"], default="fast", help="renderer backend"
    )


def parse_background(text: str) -> tuple[float, float, float]:
    """``"r,g,b"`` -> three finite floats; anything else is a one-line UserError."""
    from ..errors import UserError

    parts = [s.strip() for s in text.split(",")]
    try:
        vals = [float(s) for s in parts]
    except ValueError:
        vals = []
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise UserError(
            f"expected three numbers r,g,b (e.g. 1,1,1), got {text!r}", where="--background"
        )
    return vals[0], vals[1], vals[2]


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..camera import read_cameras_json
    from ..errors import UserError
    from ..render import render
    from ..scene.ply import read_ply

    bg = parse_background(args.background)
    cams = read_cameras_json(args.cameras)
    if not cams:
        raise UserError("no cameras in the file", where=str(args.cameras))
    if not 0 <= args.index < len(cams):
        raise UserError(
            f"camera index {args.index} out of range 0..{len(cams) - 1}", where=str(args.cameras)
        )
    gaussians = read_ply(args.ply)
    out = render(gaussians, cams[args.index], background=bg, backend=args.backend)
    stem = Path(args.out)
    if stem.suffix.lower() in (".npy", ".png"):
        stem = stem.with_suffix("")
    # Each file is written under a temporary name and renamed: a full or read-only disk is one
    # line, and an earlier OUT.npy / OUT.png is left as it was.
    with outdir.writing(stem.parent, "output folder"):
        stem.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    np.save(buf, out.image)
    outdir.write_file(stem.with_suffix(".npy"), buf.getvalue(), what="image")
    write_png(stem.with_suffix(".png"), out.image)
    return 0


def write_png(path: Path, image) -> None:  # [H, W, 3] float
    """Save a float image as 8-bit PNG (clipped to [0, 1], rounded to nearest), atomically."""
    import numpy as np
    from PIL import Image

    img8 = (np.clip(image, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(img8).save(buf, format="PNG")
    outdir.write_file(path, buf.getvalue(), what="image")
