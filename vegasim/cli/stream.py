"""Inspect or check an encoded stream.

``vegasim stream info STREAM`` prints the summary table kept in the manifest (``--json``:
the summary as JSON, with ``compression_rate`` as a fraction and ``encoder_psnr_mean`` in
dB); ``vegasim stream verify STREAM`` checks every chunk's sha256 against the manifest and
prints one line per bad chunk (exit code 2 if any).
"""

from __future__ import annotations

import argparse
import json
import sys

HELP = "show a stream's summary or verify its checksums"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=["info", "verify"], help="what to do")
    p.add_argument("stream", help="stream folder (as vegasim encode prints it)")
    p.add_argument("--json", action="store_true", help="info: print JSON")


def run(args: argparse.Namespace) -> int:
    from ..codec.container import StreamReader

    r = StreamReader(args.stream)
    m = r.manifest
    if args.action == "verify":
        bad = r.verify()
        for line in bad:
            sys.stderr.write(f"vegasim stream: error: {line}\n")
        if bad:
            return 2
        total = sum(g.nbytes for g in m.govs)
        sys.stdout.write(f"{args.stream}: ok ({len(m.govs)} chunks, {total:,} bytes, sha256 verified)\n")
        return 0
    if args.json:
        out = {
            "path": str(r.path),
            "format_version": m.version,
            "codec": m.codec,
            "colour": m.colour,
            "scene": m.scene,
            "n_objects": len(m.objects),
            "n_govs": len(m.govs),
            "chunk_bytes": [g.nbytes for g in m.govs],
            **m.summary,
        }
        sys.stdout.write(json.dumps(out, indent=1) + "\n")
        return 0
    from .encode import format_summary

    if not m.summary:
        sys.stdout.write(f"{args.stream}: {m.codec} stream of {m.n_frames} frames (no summary)\n")
        return 0
    sys.stdout.write(format_summary(m.summary, m, path=str(r.path)))
    return 0
