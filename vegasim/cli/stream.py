"""Inspect or check an encoded stream.

``vegasim stream info STREAM`` prints the summary table kept in the manifest (``--json``:
the summary as JSON, with ``compression_rate`` as a fraction and ``encoder_psnr_mean`` in
dB), after checking the manifest and every chunk's header against it (no tensor data is
read); ``vegasim stream verify STREAM`` checks the manifest (its digest, every value) and
every chunk (size, sha256, tensors against the manifest) and prints one line per problem
(exit code 2 if any). A stream is untrusted input: docs/stream-format.md says what it may
contain.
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
    import math

    from ..codec.container import StreamReader, first_problem
    from ..codec.manifest_parse import QUALITY_KEYS
    from ..codec.stream import summarise

    r = StreamReader(args.stream)  # a bad manifest is one UserError line (exit 2)
    m = r.manifest
    bad = r.verify() if args.action == "verify" else r.check_headers()
    if bad and args.action == "info":  # info names the first problem; verify lists them all
        bad = [first_problem(bad)]
    for line in bad:
        sys.stderr.write(f"vegasim stream: error: {line}\n")
    if bad:
        return 2
    if args.action == "verify":
        total = sum(g.nbytes for g in m.govs)
        digest = (
            "manifest digest verified"
            if r.digest_verified
            else f"format {m.version}: the manifest has no digest"
        )
        sys.stdout.write(
            f"{args.stream}: ok ({len(m.govs)} chunks, {total:,} bytes, sha256 verified; {digest})\n"
        )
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
    # The size figures are the manifest's own (checked against it); quality it may lack.
    summary = {**{k: math.nan for k in QUALITY_KEYS}, **m.summary, **summarise(m)}
    sys.stdout.write(format_summary(summary, m, path=str(r.path)))
    return 0
