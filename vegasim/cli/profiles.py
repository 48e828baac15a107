"""List the device profiles and processor configurations, or show one profile.

``vegasim profiles`` prints one line per device and configuration; ``vegasim profiles show
NAME`` prints a device's processors and every latency model as ``t = a + b·feature``.
"""

from __future__ import annotations

import argparse
import sys

HELP = "list device profiles and processor configurations"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "action", nargs="?", choices=["list", "show"], default="list", help="list all, or show one"
    )
    p.add_argument("name", nargs="?", help="device name or profile TOML path (for show)")


def run(args: argparse.Namespace) -> int:
    from ..errors import UserError
    from ..soc.configs import CONFIGS
    from ..soc.profile import list_profiles, load_profile

    out = sys.stdout
    if args.action == "show":
        if not args.name:
            raise UserError(
                "profiles show needs a device name; valid names: " + ", ".join(list_profiles())
            )
        out.write(format_profile(load_profile(args.name)))
        return 0
    out.write("devices:\n")
    for name in list_profiles():
        out.write(f"  {load_profile(name).summary()}\n")
    out.write("configurations:\n")
    for c in CONFIGS.values():
        out.write(f"  {c.name:12s} {c.description}\n")
    return 0


def format_profile(p) -> str:
    """A profile as readable text: processors, thermal model, latency models."""
    lines = [f"{p.name}: {p.description}", f"  source: {p.source}", "  processors:"]
    for n, s in p.processors.items():
        lines.append(
            f"    {n:4s} kind={s.kind} lanes={s.lanes} idle={s.idle_w:g} W active={s.active_w:g} W jitter sigma={s.jitter_sigma:g}"
        )
    t = p.thermal
    lines.append(
        f"  thermal (off unless enabled): tau={t.tau_s:g} s threshold={t.threshold:g} slope={t.slope:g} min_speed={t.min_speed:g}"
    )
    lines.append("  latency models (ms):")
    for (task, proc), m in sorted(p.models.items()):
        terms = " + ".join(f"{b:.3g}·{f}" for f, b in m.coef.items())
        lines.append(
            f"    {task + '.' + proc:16s} t = {m.a_ms:g}" + (f" + {terms}" if terms else "")
        )
        if "gaussians" in m.coef or "gaussians_log2" in m.coef:
            lines[-1] += (
                f"    [10K Gaussians: {m.predict_ms(gaussians=1e4, gaussians_log2=1e4 * 13.2877):.3g} ms]"
            )
    return "\n".join(lines) + "\n"
