"""Play a scenario on a simulated phone: the view-adaptive Vega player of the paper's §6.

The stream is encoded on demand through the encoder's cache. Each shown frame is simulated on
the device's processors (the policy decides which objects to compute where, under the frame
budget) and, unless --no-render, really decoded, rasterized and compared with ground truth.
The run directory gets summary.json, frames.csv, objects.csv and trace.json (open it in
https://ui.perfetto.dev); it is written under a temporary name and renamed when complete.
Exit code 2 on bad input, and when playback gave up (a dead or far too slow link: the run
directory is still written, with its stalls).
"""

from __future__ import annotations

import argparse
import sys

from .options import add_scenario_options, scenario_overrides

HELP = "play a scenario with a policy on a simulated device"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", help="scenario file, or a shipped scenario's name (quickstart, kitchen, court)"
    )
    from ..policies import list_policies  # built-ins and installed entry points

    p.add_argument("--policy", help=f"scheduling policy ({', '.join(list_policies())})")
    p.add_argument("--device", help="device profile name or profile TOML path")
    p.add_argument("--config", help="processor configuration: cpu, cpu+gpu, cpu+gpu+npu")
    p.add_argument(
        "--out",
        help="run directory (default: the scenario's output.dir); only an empty folder "
        "or an earlier run is replaced",
    )
    p.add_argument("--seed", type=int, help="seed of every random stream of the run")
    add_scenario_options(
        p, set_help="override a scenario key, e.g. --set player.safety_margin=0.05 (repeatable)"
    )
    p.add_argument(
        "--no-render", action="store_true", help="timeline only: no decoding, images or quality"
    )
    p.add_argument(
        "--save-frames", action="store_true", help="write rendered and ground-truth PNGs"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..run import run_scenario

    overrides = scenario_overrides(args)
    for key, val in (
        ("player.policy", args.policy),
        ("device.name", args.device),
        ("device.config", args.config),
        ("seed", args.seed),
    ):
        if val is not None:
            overrides[key] = val
    if args.save_frames:
        overrides["output.save_frames"] = True
    res = run_scenario(
        args.scenario,
        overrides=overrides,
        out=args.out,
        render=not args.no_render,
        progress=not args.no_progress and sys.stderr.isatty(),
    )
    s = res.summary
    w = sys.stdout.write
    w(
        f"{s['scenario']}: {s['policy']} on {s['device']} ({s['config']}), seed {s['seed']}, stream {s['stream']}\n"
    )
    w(
        f"  fps {s['fps']:.2f}   deadlines met {_pct(s['deadline_met_ratio'])}   "
        f"latency p50/p95/p99 {_ms(s['latency_p50_ms'])}/{_ms(s['latency_p95_ms'])}/{_ms(s['latency_p99_ms'])} ms\n"
    )
    w(
        f"  objects computed {_num(s['objects_computed_mean'])} of {s['objects']}   start-up {_ms(s['startup_ms'])} ms   "
        f"stalls {s['stall_count']} ({s['stall_ms']:.0f} ms)"
        + ("   GAVE UP" if s["gave_up"] else "")
        + "\n"
    )
    if s.get("psnr_mean") is not None:
        w(
            f"  PSNR {s['psnr_mean']:.2f} dB   SSIM {s['ssim_mean']:.4f}   ΔE2000 {s['delta_e2000_mean']:.3f}"
            + (
                f"   (all fresh: {s['psnr_fresh_mean']:.2f} dB)"
                if s.get("psnr_fresh_mean") is not None
                else ""
            )
            + "\n"
        )
    w(
        f"  energy {_num(s['energy_per_frame_mj'])} mJ/frame   wall {s['wall']['wall_total_s']:.1f} s\n"
    )
    w(f"wrote {res.run_dir}\n")
    if s["gave_up"]:
        # The run is written (its stalls are in summary.json), but playback did not finish:
        # a script should not take it for a good run.
        from ..network import give_up_message
        from ..run import resolve

        net = resolve(args.scenario, overrides).network
        sys.stderr.write(
            f"vegasim run: error: {give_up_message(s, net.trace, net.stall_allowance_s, net.rtt_ms)}\n"
        )
        return 2
    return 0


def _pct(x):
    return "n/a" if x is None else f"{100 * x:.1f}%"


def _ms(x):
    return "n/a" if x is None else f"{x:.1f}"


def _num(x):
    return "n/a" if x is None else f"{x:.1f}"
