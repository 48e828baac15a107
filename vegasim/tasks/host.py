"""Measure this machine's own task kernels: the rows ``vegasim calibrate --host`` fits.

Each task's real computation (the same code the player runs) is timed on synthetic inputs of
several sizes; every row is the median of ``repeats`` runs after one warm-up run:

=============  =====================================================  =====================
task           kernel                                                 rows for processors
=============  =====================================================  =====================
hash           :meth:`ColourDecoder.embed` (big + tiny table, numba)  cpu, gpu
mlp            :meth:`ColourDecoder.mlp` fp32 / int8 (onnxruntime)    cpu, gpu (fp32); npu (int8)
sort           :func:`vegasim.tasks.sort.depth_sort` (numpy)          cpu (n·log2 n), gpu (n)
raster         :func:`vegasim.render.render` (numba fast path)        gpu
reconstruct    copying an object's four attribute arrays              cpu
cull           :func:`vegasim.tasks.cull.visible_boxes`               cpu
gov_switch     converting a big table from fp16 to fp32               cpu
=============  =====================================================  =====================

A laptop has no phone NPU and its "GPU" kernels here run on the CPU cores, so the simulated
processors all run at this machine's CPU speed; simulating them as separate processors
still overlaps their work as a phone would. That is the point of "this laptop as the phone":
its kernel speeds in the phone's pipeline, not a model of its own GPU.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def _median_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up: compilation, caches, allocator
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)) * 1e3


def _random_key_colour(spec, rng: np.random.Generator):
    from ..codec.colour_spec import KeyColour

    big = (rng.standard_normal((spec.big.n_entries, spec.big.features)) * 1e-2).astype(np.float16)
    mlp = {}
    for i, (n_in, n_out) in enumerate(spec.mlp.shapes):
        mlp[f"w{i}"] = (rng.standard_normal((n_in, n_out)) / np.sqrt(n_in)).astype(np.float32)
        mlp[f"b{i}"] = np.zeros(n_out, np.float32)
    act = np.tile(np.array([[-2.0, 2.0]], np.float32), (spec.mlp.layers + 3, 1))
    act[-2:] = [[0.0, 1.0], [-4.0, 4.0]]
    return KeyColour(big, mlp, np.array([[-1, -1, -1], [1, 1, 1]], np.float32), act)


def measure_host(
    sizes: tuple[int, ...] = (2000, 5000, 10000, 20000, 40000),
    repeats: int = 5,
    progress: Callable[[str], None] | None = None,
    raster_sizes: tuple[int, ...] = (5000, 20000, 60000),
) -> list[dict[str, float | str]]:
    """Measurement rows (``task``, ``processor``, features, ``latency_ms``) for
    :func:`vegasim.soc.calibrate.fit_models` (see the module docstring)."""
    from ..camera import Camera
    from ..codec.colour_spec import ColourSpec, ResidualColour
    from ..codec.decode import ColourDecoder
    from ..codec.stream import unit_dirs
    from ..gaussians import Gaussians
    from ..render import render
    from ..scenario_tables import EncoderConfig
    from .cull import visible_boxes
    from .sort import depth_sort, sort_features

    say = progress or (lambda s: None)
    rng = np.random.default_rng(np.random.SeedSequence(0xCA11B))
    spec = ColourSpec.from_config(EncoderConfig())
    key = _random_key_colour(spec, rng)
    tiny = ResidualColour(
        (rng.standard_normal((spec.tiny.n_entries, spec.tiny.features)) * 1e-2).astype(np.float16)
    )
    fp32 = ColourDecoder(spec, key, mlp="fp32")
    int8 = ColourDecoder(spec, key, mlp="int8")
    cam = Camera.look_at((0, 0, -3), (0, 0, 0), width=640, height=360, fov_x_deg=60)
    rows: list[dict[str, float | str]] = []

    def add(task: str, procs: tuple[str, ...], ms: float, **feats: float) -> None:
        for p in procs:
            rows.append({"task": task, "processor": p, **feats, "latency_ms": ms})

    for n in sizes:
        say(f"hash/mlp/sort/reconstruct at {n} Gaussians")
        pos = rng.uniform(-0.9, 0.9, (n, 3)).astype(np.float32)
        emb = fp32.embed(pos, tiny)
        dirs = unit_dirs(pos, cam.position)
        add("hash", ("cpu", "gpu"), _median_ms(lambda: fp32.embed(pos, tiny), repeats), gaussians=n)
        add("mlp", ("cpu", "gpu"), _median_ms(lambda: fp32.mlp(emb, dirs), repeats), gaussians=n)
        add("mlp", ("npu",), _median_ms(lambda: int8.mlp(emb, dirs), repeats), gaussians=n)
        t = _median_ms(lambda: depth_sort(pos, cam), repeats)
        f = sort_features(n)
        add("sort", ("cpu",), t, gaussians_log2=f["gaussians_log2"])
        add("sort", ("gpu",), t, gaussians=n)
        attrs = [
            pos,
            rng.standard_normal((n, 4)).astype(np.float32),
            np.full((n, 3), 0.01, np.float32),
            np.full(n, 0.5, np.float32),
        ]
        add(
            "reconstruct",
            ("cpu",),
            _median_ms(lambda: [a.copy() for a in attrs], repeats),
            gaussians=n,
        )
    say("raster")
    for n in raster_sizes:
        for s in (0.004, 0.02):
            q = rng.standard_normal((n, 4))
            q /= np.linalg.norm(q, axis=1, keepdims=True)
            g = Gaussians(
                rng.uniform(-1, 1, (n, 3)),
                q,
                np.full((n, 3), s),
                np.full(n, 0.6),
                np.zeros((n, 1, 3)),
                np.zeros(n, np.int32),
            )
            colours = rng.uniform(0, 1, (n, 3)).astype(np.float32)
            for w, h in ((320, 180), (640, 360)):
                c = cam.with_size(w, h)
                pairs = render(g, c, colors=colours).stats["tile_pairs"]
                t = _median_ms(lambda: render(g, c, colors=colours), max(2, repeats // 2))
                add("raster", ("gpu",), t, gaussians=n, tile_pairs=pairs, pixels=w * h)
    say("cull and GOV switch")
    for k in (10, 50, 200, 1000):
        boxes = np.sort(rng.uniform(-5, 5, (k, 2, 3)), axis=1)
        planes = cam.frustum_planes()
        add("cull", ("cpu",), _median_ms(lambda: visible_boxes(boxes, planes), repeats), objects=k)
    for mb in (1, 6, 24):
        table = np.zeros((mb * 2**20 // 4, 2), np.float16)
        add(
            "gov_switch",
            ("cpu",),
            _median_ms(lambda: np.ascontiguousarray(table, np.float32), repeats),
            bytes=table.nbytes,
        )
    return rows
