"""Results that do not depend on the host: the numba kernels give the same bits when compiled
for numba's ``generic`` x86-64 target (SSE2 only, the floor of every x86-64 CPU) as for the
host's own (AVX2 or AVX-512), and with 1 or 2 threads.

Why bit-identical is the right expectation, not a tolerance: no vegasim kernel is compiled
with ``fastmath`` (checked below), so LLVM may neither reassociate a floating-point sum (a
vectorised reduction would need it) nor contract a multiply and an add into an FMA; a wider
vector unit therefore computes each value with the same operations in the same order. The
parallel loops write disjoint outputs (tiles, points, levels, rows) and the renderer and the
colour lookup reduce nothing across threads. What may still differ between *machines* is the
last bit of libm's ``exp``/``pow`` (glibc picks an FMA variant by CPU at run time, the same
for both targets on one machine); the int8 colour MLP is exact integer arithmetic and cannot
differ (tests/test_onnx_mlp.py holds it to the integer reference).

Each side runs in a fresh interpreter (numba fixes its target at import); the generic side
compiles every kernel it uses into its own numba cache in a temporary folder.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

# Renders a small scene (SH and given colours + a stale order, with depth, alpha and the
# object map), scores it, and decodes colours (big, big + tiny; fp32 and int8 MLP), each with
# 1 and 2 numba threads; saves everything to the .npz named by argv[1].
SCRIPT = r"""
import sys
import numpy as np
from vegasim._jit import numba_threads
from vegasim.camera import Camera
from vegasim.codec import colour_kernels as ck
from vegasim.codec.colour import ColourSpec, KeyColour, ResidualColour
from vegasim.codec.decode import ColourDecoder
from vegasim.codec.hashgrid import GridSpec
from vegasim.codec.mlp import MLPSpec
from vegasim.render import render
from vegasim.render.metrics import delta_e2000, psnr, ssim
from vegasim.testing.scenes import edge_case_scene

out = {}
cam = Camera.look_at((0.3, 0.1, -1.0), (0.0, 0.0, 3.0), width=96, height=64, fov_x_deg=70)
g = edge_case_scene(700, cam, seed=3, sh_degree=3)
rng = np.random.default_rng(0)
colors = rng.uniform(-0.2, 1.2, (g.n, 3)).astype(np.float32)
order = rng.permutation(g.n)[:500]
for t in (1, 2):
    with numba_threads(t):
        a = render(g, cam, background=(0.2, 0.5, 1.0), depth=True, alpha=True, object_map=True)
        b = render(g, cam, colors=colors, order=order, depth=True)
    for k in ("image", "depth", "alpha", "object_map"):
        out[f"sh_{k}_t{t}"] = getattr(a, k)
    out[f"rgb_image_t{t}"], out[f"rgb_depth_t{t}"] = b.image, b.depth
out["metrics"] = np.array([psnr(a.image, b.image), ssim(a.image, b.image),
                           delta_e2000(a.image, b.image)])

grid = dict(levels=6, base_resolution=4, finest_resolution=96)
spec = ColourSpec(GridSpec(log2_table=13, **grid), GridSpec(log2_table=7, **grid),
                  MLPSpec(n_embedding=12, hidden=32))
big = rng.uniform(-1, 1, (spec.big.n_entries, 2)).astype(np.float16)
tiny = rng.uniform(-0.3, 0.3, (spec.tiny.n_entries, 2)).astype(np.float16)
mlp = {}
for i, (n_in, n_out) in enumerate(spec.mlp.shapes):
    mlp[f"w{i}"] = rng.uniform(-2, 2, (n_in, n_out)).astype(np.float32) / np.sqrt(n_in)
    mlp[f"b{i}"] = rng.uniform(-0.5, 0.5, n_out).astype(np.float32)
pos = rng.uniform(-1.2, 1.2, (3000, 3)).astype(np.float32)  # some outside the box
dirs = rng.normal(size=(3000, 3)).astype(np.float32)
dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
aabb = np.array([[-1, -1, -1], [1, 1, 1]], np.float32)
# int8 calibration: min/max of every tensor on these inputs (numpy, float32)
probe = ColourDecoder(spec, KeyColour(big, mlp, aabb, np.zeros((5, 2), np.float32)), threads=1)
emb = probe.embed(pos)
dsh = np.empty((3000, 16), np.float32)
ck.sh_basis(dirs, dsh)
h = emb @ mlp["w0"][:12] + dsh @ mlp["w0"][12:] + mlp["b0"]
ts = [emb, dsh]
for i in (1, 2):
    h = np.maximum(h, 0)
    ts.append(h)
    h = h @ mlp[f"w{i}"] + mlp[f"b{i}"]
ts.append(h)
act = np.array([[t.min(), t.max()] for t in ts], np.float32)
key, res = KeyColour(big, mlp, aabb, act), ResidualColour(tiny)
for t in (1, 2):
    for kind in ("fp32", "int8"):
        dec = ColourDecoder(spec, key, mlp=kind, threads=t)
        out[f"emb_t{t}"] = dec.embed(pos)
        out[f"emb_res_t{t}"] = dec.embed(pos, res)
        out[f"{kind}_t{t}"] = dec.colours(pos, dirs)
        out[f"{kind}_res_t{t}"] = dec.colours(pos, dirs, res)
    with numba_threads(t):
        sh = np.empty((3000, 16), np.float32)
        ck.sh_basis(dirs, sh)
        out[f"sh_basis_t{t}"] = sh
from numba.core.registry import cpu_target
codegen = cpu_target.target_context.codegen()
target = np.array([codegen._get_host_cpu_name(), codegen._get_host_cpu_features()])
np.savez(sys.argv[1], target=target, **out)
"""


def _run(tmp_path: Path, name: str, env_extra: dict[str, str]) -> dict[str, np.ndarray]:
    out = tmp_path / f"{name}.npz"
    env = {**os.environ, "NUMBA_NUM_THREADS": "2", **env_extra}
    env.pop("NUMBA_CPU_FEATURES", None)
    if "NUMBA_CPU_NAME" not in env_extra:
        env.pop("NUMBA_CPU_NAME", None)
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(out)], cwd=ROOT, env=env,
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    with np.load(out) as z:
        return dict(z)


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> tuple[dict, dict]:
    tmp = tmp_path_factory.mktemp("host-independence")
    generic = _run(tmp, "generic", {
        "NUMBA_CPU_NAME": "generic", "NUMBA_CACHE_DIR": str(tmp / "numba-generic"),
    })  # fmt: skip
    host = _run(tmp, "host", {})
    return generic, host


@pytest.mark.slow
def test_generic_and_host_targets_give_the_same_bits(results) -> None:
    generic, host = results
    assert generic.pop("target").tolist() == ["generic", ""]  # SSE2 only: no AVX, no FMA
    assert host.pop("target")[0] not in ("generic", "")
    assert sorted(generic) == sorted(host)
    for k in sorted(host):
        np.testing.assert_array_equal(generic[k], host[k], err_msg=k)
    assert float(host["sh_alpha_t1"].max()) > 0.5  # the scene is drawn
    assert float(np.abs(host["emb_res_t1"] - host["emb_t1"]).max()) > 0.01  # the tiny table adds


@pytest.mark.slow
def test_one_and_two_threads_give_the_same_bits(results) -> None:
    for side in results:
        for k in sorted(side):  # "target" ends in neither
            if k.endswith("_t1"):
                np.testing.assert_array_equal(side[k], side[k[:-1] + "2"], err_msg=k)


def test_no_kernel_is_compiled_with_fastmath() -> None:
    """The premise of the bit-identity above: fastmath lets LLVM reassociate and contract, so
    results would depend on the vector width (and need a tolerance instead)."""
    from numba.core.registry import CPUDispatcher

    checked = 0
    for path in sorted((ROOT / "vegasim").rglob("*.py")):
        if "njit" not in path.read_text() or path.name == "_jit.py":
            continue
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        for attr, obj in vars(importlib.import_module(name)).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == name:
                assert not obj.targetoptions.get("fastmath"), f"{name}.{attr}"
                checked += 1
    assert checked >= 20  # the renderer's and the colour codec's kernels at least
