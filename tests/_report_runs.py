"""Tiny run directories for the report and viz tests, built in seconds.

Timeline-only runs of a hand-made stream layout (:func:`synthetic_layout`, six objects like the
quickstart scene's) with the quickstart scene at a small scale for the cameras, so no encoding
happens; quality columns and saved images are filled in with seeded synthetic values, as a
rendering run would write them (the report only reads files)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd

SMALL = {"scene.scale": 0.05, "render.width": 96, "render.height": 54, "scene.frames": 24}


def make_run(
    out: Path,
    *,
    policy: str = "vega",
    device: str = "galaxy-s24",
    seed: int = 0,
    frames: int = 24,
    images: bool = True,
    config: str = "cpu+gpu+npu",
) -> Path:
    from vegasim.playback.layout import synthetic_layout
    from vegasim.playback.outputs import RunDir
    from vegasim.player import play
    from vegasim.scenario import load_scenario
    from vegasim.scene import build_scene

    sc = load_scenario(
        "quickstart",
        {
            **SMALL,
            "scene.frames": frames,
            "player.policy": policy,
            "device.name": device,
            "device.config": config,
            "seed": seed,
        },
    )
    scene = build_scene(sc)
    # Heavy enough objects that some frames miss the deadline on the S24 (the timeline has something to show).
    lay = synthetic_layout(
        n_objects=6, n_frames=frames, gaussians=[150_000, 40_000, 30_000, 60_000, 20_000, 10_000]
    )
    # The scene's own per-frame boxes, so that the viewer's camera sees and culls what it would.
    boxes = np.zeros((frames, 6, 2, 3))
    for v in range(frames):
        g = scene.frame(v)
        for oid, ix in g.object_index.items():
            boxes[v, oid] = g.means[ix].min(axis=0), g.means[ix].max(axis=0)
    lay = dataclasses.replace(lay, boxes=boxes)
    rd = RunDir(out)
    play(sc, rd, render=False, layout=lay, scene=scene)
    rd.commit()
    f = pd.read_csv(out / "frames.csv")
    rng = np.random.default_rng(seed)
    base = {"vega": 30.0, "random": 29.0, "all": 31.0}.get(policy, 28.0)
    f["psnr_db"] = base + rng.normal(0, 0.3, len(f))
    f["ssim"] = 0.9 + rng.normal(0, 0.01, len(f))
    f["delta_e2000"] = 2 + rng.normal(0, 0.1, len(f))
    f.to_csv(out / "frames.csv", index=False)
    s = json.loads((out / "summary.json").read_text())
    s.update(
        psnr_mean=float(f.psnr_db.mean()),
        ssim_mean=float(f.ssim.mean()),
        delta_e2000_mean=float(f.delta_e2000.mean()),
    )
    # A stream's summary names its objects; the hand-made layout has none, the scene does.
    s["object_names"] = s.get("object_names") or {str(o.id): o.name for o in scene.objects}
    (out / "summary.json").write_text(json.dumps(s))
    if images:
        from PIL import Image

        (out / "frames").mkdir()
        yy, xx = np.mgrid[0:54, 0:96] / 54.0
        for k in f.frame[:: max(1, len(f) // 4)]:
            gt = np.stack([xx / 2, yy, 0.5 + 0.5 * np.sin(8 * xx + k)], -1).clip(0, 1)
            r = (gt + rng.normal(0, 0.05, gt.shape)).clip(0, 1)
            Image.fromarray((gt * 255).astype(np.uint8)).save(out / "frames" / f"{k:05d}-truth.png")
            Image.fromarray((r * 255).astype(np.uint8)).save(out / "frames" / f"{k:05d}-render.png")
    return out


def make_grid(
    root: Path, policies=("vega", "random", "all"), devices=("galaxy-s24", "galaxy-s25"), seeds=(0,)
) -> list[Path]:
    dirs = []
    for seed in seeds:
        for dev in devices:
            for pol in policies:
                dirs.append(
                    make_run(
                        root / f"{pol}-{dev}-s{seed}",
                        policy=pol,
                        device=dev,
                        seed=seed,
                        images=seed == seeds[0],
                    )
                )
    return dirs


def non_blank(png: Path, min_std: float = 8.0) -> bool:
    """An image with something on it: not one flat colour."""
    from PIL import Image

    a = np.asarray(Image.open(png).convert("L"), np.float32)
    return a.size > 0 and float(a.std()) > min_std


EIGHT_POLICIES = ("vega", "random", "all", "optimal", "dyn-only", "prox-only", "critical", "oracle")
"""Every built-in policy and the oracle: the most a report is expected to hold."""


def clone_run(
    src: Path, out: Path, policy: str, *, seed: int = 0, psnr: float = 30.0, ssim: float = 0.9
) -> Path:
    """A copy of run ``src`` relabelled as ``policy`` with its own seeded quality columns (PSNR
    around ``psnr``, SSIM around ``ssim``) and, per object, its own share of computed frames:
    a report's figures for many policies in milliseconds instead of a run each. The policy need
    not be registered (the report reads files only)."""
    import shutil

    shutil.copytree(src, out)
    rng = np.random.default_rng([seed, sum(map(ord, policy))])
    f = pd.read_csv(out / "frames.csv")
    f["psnr_db"] = psnr + rng.normal(0, 0.3, len(f))
    # Below 1 as a real SSIM is, with a multiplicative spread of 1 − SSIM across replicates.
    f["ssim"] = 1.0 - (1.0 - ssim) * np.exp(rng.normal(0, 0.3, len(f)))
    f.to_csv(out / "frames.csv", index=False)
    o = pd.read_csv(out / "objects.csv")
    computed = o["state"].isin(["cpu", "gpu"])
    keep = rng.uniform(size=o["object"].max() + 1)[
        o["object"]
    ]  # each object's chance to stay computed
    o.loc[computed & (rng.uniform(size=len(o)) > keep), "state"] = "reuse"
    o.to_csv(out / "objects.csv", index=False)
    s = json.loads((out / "summary.json").read_text())
    s.update(policy=policy, psnr_mean=float(f.psnr_db.mean()), ssim_mean=float(f.ssim.mean()))
    (out / "summary.json").write_text(json.dumps(s))
    return out


def make_policies(
    root: Path, policies=EIGHT_POLICIES, seeds=(0, 1), ssim: float = 0.9, device: str = "galaxy-s24"
) -> list[Path]:
    """Runs of ``policies`` × ``seeds`` on one device: one real timeline-only run per seed,
    cloned for each policy (:func:`clone_run`)."""
    dirs = []
    for seed in seeds:
        base = make_run(root / f"base-s{seed}", device=device, seed=seed)
        for i, pol in enumerate(policies):
            dirs.append(
                clone_run(
                    base, root / f"{pol}-s{seed}", pol, seed=seed, psnr=30.0 - 0.3 * i, ssim=ssim
                )
            )
    return dirs
