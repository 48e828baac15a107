"""What the oracle's image probe costs per frame: the tile-masked probe against the two whole
images per object it stands for, in one process, on the same frames.

    python benchmarks/probe_bench.py                          # court-testcam, frames 1-8
    python benchmarks/probe_bench.py --scenario quickstart --frames 12

Every object is computed at frame 0 (as a player that just started would have it), then, for
each later frame, the probe is asked about every visible object: once as the oracle asks
(:class:`vegasim.playback.probe.ImageProbe`, tiles masked) and once by rendering the whole
frame with everything reused and with each object computed. Printed: the median per frame of
each (wall and the process's CPU time: on a shared machine the CPU time is the one to
quote), their ratio, and the largest difference of the answers (they are the same number to
float64 rounding).
"""

from __future__ import annotations

import argparse
import statistics
import time

from vegasim.machine import machine_line


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="court-testcam")
    ap.add_argument("--frames", type=int, default=8, help="probed frames after frame 0")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = ap.parse_args(argv)

    from vegasim.playback.content import layout_from_reader
    from vegasim.playback.groundtruth import GroundTruth
    from vegasim.playback.probe import _same
    from vegasim.playback.quality import FrameQuality
    from vegasim.player import Cameras, open_stream, viewpoint_of
    from vegasim.render.metrics import mse
    from vegasim.scenario import load_scenario, parse_override
    from vegasim.scene import build_scene

    sc = load_scenario(a.scenario, dict(parse_override(x) for x in a.set))
    print(machine_line())
    scene = build_scene(sc)
    stream = open_stream(sc)
    layout = layout_from_reader(stream)
    cams = Cameras(viewpoint_of(sc, scene), sc.render.width, sc.render.height, sc.render.fov_deg)
    fq = FrameQuality(
        stream,
        layout,
        GroundTruth(scene, sc.render.background),
        mlp="int8",
        reuse=sc.player.reuse,
        order=sc.player.order,
        background=sc.render.background,
        fresh_every=0,
        threads=None,
    )
    ids = [int(i) for i in layout.object_ids]
    fps = sc.scene.fps
    fq.compute(0, 0, cams.camera_at(0.0), ids)
    held = dict(fq.results)
    exact = fq.order == "exact"
    masked, whole, worst, renders = [], [], 0.0, 0
    for f in range(1, a.frames + 1):
        cam = cams.camera_at(f / fps)
        fq.results = dict(held)
        probe = fq.probe(f, f, cam, ids, f)
        fresh = fq.prepared.setdefault(f, {})  # decoded before either is timed
        for o in ids:
            fresh[o] = fq._fresh_result(f, o, cam)
        gt = probe._gt()
        t, c = time.perf_counter(), time.process_time()
        got = probe.error_removed(ids)
        masked.append((time.perf_counter() - t, time.process_time() - c))
        renders += probe.renders
        t, c = time.perf_counter(), time.process_time()
        base = mse(fq._raster([probe._part(o, held[o]) for o in ids], cam, exact=exact)[0], gt)
        for o in ids:
            if _same(held[o], fresh[o]):
                continue  # 0 without a render, on either path
            parts = [probe._part(j, fresh[o] if j == o else held[j]) for j in ids]
            want = base - mse(fq._raster(parts, cam, exact=exact)[0], gt)
            worst = max(worst, abs(got[o] - want) / max(abs(want), 1e-30))
        whole.append((time.perf_counter() - t, time.process_time() - c))
    (mw, mc), (ww, wc) = (
        [statistics.median(x[i] for x in xs) for i in (0, 1)] for xs in (masked, whole)
    )
    print(
        f"{a.scenario}: {len(ids)} objects, {a.frames} frames, {renders} masked renders "
        "(medians per frame, decodes not timed)\n"
        f"  probe, tiles masked: {mw * 1e3:8.1f} ms wall, {mc * 1e3:8.1f} ms CPU\n"
        f"  whole images:        {ww * 1e3:8.1f} ms wall, {wc * 1e3:8.1f} ms CPU "
        "(1 + one per changed object)\n"
        f"  whole / masked: {ww / mw:.2f}x wall, {wc / mc:.2f}x CPU; largest relative "
        f"difference of the answers {worst:.1e}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
