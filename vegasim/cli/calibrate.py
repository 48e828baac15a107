"""Fit a device profile's latency models from measured task runs.

MEASUREMENTS.csv has one row per measured run: ``task,processor,<feature columns>,latency_ms``
(features: gaussians, gaussians_log2, objects, tile_pairs, pixels, bytes). Every
(task, processor) group is fitted by non-negative least squares; R² and residuals are
printed; too few rows or a singular fit is an error. The written profile takes its
processors, power figures and unfitted models from ``--base``.

With ``--host`` nothing is read: this machine's own hash, MLP, sort, raster, reconstruction,
culling and GOV-switch kernels are timed (:mod:`vegasim.tasks.host`), fitted the same way and
written as the ``host`` profile (default: the cache's ``profiles/host.toml``, where
``--device host`` finds it), so that a run can simulate "this laptop as the phone".

The profile is written under a temporary name and renamed into place; an existing file is
only replaced when it is a profile ``vegasim calibrate`` wrote (its first line says so).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import outdir

HELP = "fit latency models from measurements into a device profile"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("measurements", nargs="?", help="CSV of measured task runs (not with --host)")
    p.add_argument("--device", help="name of the new device profile (--host: host)")
    p.add_argument("--out", help="profile TOML to write (--host: the cache's profiles/host.toml)")
    p.add_argument(
        "--base", default="galaxy-s24", help="profile giving processors, power and unfitted models"
    )
    p.add_argument(
        "--host",
        action="store_true",
        help="measure this machine's kernels instead of reading a CSV",
    )
    p.add_argument(
        "--repeats", type=int, default=5, help="--host: timed runs per size (the median is kept)"
    )


def run(args: argparse.Namespace) -> int:
    from ..errors import UserError
    from ..soc.calibrate import fit_models, profile_toml, read_measurements
    from ..soc.profile import host_profile_path, load_profile, parse_profile

    if args.out:
        outdir.check_file(args.out, outdir.CALIBRATION)  # before any measuring or fitting
    if args.host:
        if args.measurements:
            raise UserError(
                "--host measures this machine; give no measurements file", where="calibrate"
            )
        from ..tasks.host import measure_host

        def progress(msg: str) -> None:
            sys.stderr.write(f"measuring {msg}\n")

        rows = measure_host(repeats=max(1, args.repeats), progress=progress)
        source = "host kernels"
        args.device = args.device or "host"
        args.out = args.out or str(host_profile_path())
        outdir.check_file(args.out, outdir.CALIBRATION)
        fits = fit_models(rows, where=source)
        if args.out and Path(args.out).suffix == ".csv":
            raise UserError("the profile is TOML", where=str(args.out))
    else:
        if not args.measurements or not args.device or not args.out:
            raise UserError(
                "give MEASUREMENTS.csv, --device and --out (or --host)", where="calibrate"
            )
        rows = read_measurements(args.measurements)
        source = args.measurements
        fits = fit_models(rows, where=args.measurements)
    base = load_profile(args.base)
    text = profile_toml(args.device, base, fits, source)
    import tomllib

    parse_profile(tomllib.loads(text), args.out)  # the written profile must load
    out = Path(args.out)
    if out.parent and not out.parent.is_dir():
        raise UserError("folder does not exist", where=str(out.parent))
    outdir.check_file(out, outdir.CALIBRATION)
    outdir.write_file(out, text, what="device profile")  # temporary name, then one rename
    w = sys.stdout.write
    w(f"{'model':18s} {'rows':>5s} {'R^2':>8s} {'RMSE ms':>9s} {'max |res| ms':>13s}  fit\n")
    for (task, proc), f in sorted(fits.items()):
        terms = " + ".join(f"{b:.4g}·{k}" for k, b in f.model.coef.items())
        w(
            f"{task + '.' + proc:18s} {f.n_rows:5d} {f.r2:8.4f} {f.rmse_ms:9.4g} {f.max_abs_residual_ms:13.4g}  "
            f"t = {f.model.a_ms:.4g}"
            + (f" + {terms}" if terms else "")
            + (f"  (held at 0: {', '.join(f.clamped)})" if f.clamped else "")
            + "\n"
        )
    w(f"wrote {out}\n")
    return 0
