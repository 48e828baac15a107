"""Fit a device profile's latency models from measured task runs.

MEASUREMENTS.csv has one row per measured run: ``task,processor,<feature columns>,latency_ms``
(features: gaussians, gaussians_log2, objects, tile_pairs, pixels, bytes). Every
(task, processor) group is fitted by non-negative least squares; R² and residuals are
printed; too few rows or a singular fit is an error. The written profile takes its
processors, power figures and unfitted models from ``--base``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

HELP = "fit latency models from measurements into a device profile"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("measurements", help="CSV of measured task runs")
    p.add_argument("--device", required=True, help="name of the new device profile")
    p.add_argument("--out", required=True, help="profile TOML to write")
    p.add_argument("--base", default="galaxy-s24", help="profile giving processors, power and unfitted models")


def run(args: argparse.Namespace) -> int:
    from ..errors import UserError
    from ..soc.calibrate import fit_models, profile_toml, read_measurements
    from ..soc.profile import load_profile, parse_profile

    rows = read_measurements(args.measurements)
    fits = fit_models(rows, where=args.measurements)
    base = load_profile(args.base)
    text = profile_toml(args.device, base, fits, args.measurements)
    import tomllib

    parse_profile(tomllib.loads(text), args.out)  # the written profile must load
    out = Path(args.out)
    if out.parent and not out.parent.exists():
        raise UserError("folder does not exist", where=str(out.parent))
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, out)
    w = sys.stdout.write
    w(f"{'model':18s} {'rows':>5s} {'R^2':>8s} {'RMSE ms':>9s} {'max |res| ms':>13s}  fit\n")
    for (task, proc), f in sorted(fits.items()):
        terms = " + ".join(f"{b:.4g}·{k}" for k, b in f.model.coef.items())
        w(
            f"{task + '.' + proc:18s} {f.n_rows:5d} {f.r2:8.4f} {f.rmse_ms:9.4g} {f.max_abs_residual_ms:13.4g}  "
            f"t = {f.model.a_ms:.4g}" + (f" + {terms}" if terms else "")
            + (f"  (held at 0: {', '.join(f.clamped)})" if f.clamped else "") + "\n"
        )
    w(f"wrote {out}\n")
    return 0
