"""Vega's hierarchical colour codec (paper §5.2): what the encoder trains and the player decodes.

A key frame's colour is a big multi-resolution hash grid plus a small MLP; a residual frame's
is a tiny hash grid whose embedding is *added* to the big one's (same level structure), with
the MLP of its key frame. Colour is looked up at each Gaussian's key-frame (canonical) position
(docs/architecture.md, "Hash positions"), so a residual frame passes the key-frame positions with its own
target SH. Training updates the big table and the MLP for a key frame and only the tiny table
for a residual frame. docs/codec-colour.md says how this differs from the paper.

Public API (used by the encoder and the player)::

    spec = ColourSpec.from_config(encoder_config)
    key = train_key(spec, positions, sh, aabb=..., iters=..., lr=..., batch=..., seed=...)
    res = train_residual(spec, key, key_positions, sh, iters=..., lr=..., batch=..., seed=...)
    key.tensors() / KeyColour.from_tensors(spec, d); res.tensors() / ResidualColour.from_tensors
    colour_psnr(spec, key, positions, sh, residual=res)
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Literal

import numpy as np
import torch

from . import hashgrid
from . import mlp as mlpmod
from .colour_spec import ColourSpec, GridSpec, KeyColour, ResidualColour
from .colour_train import (
    DirSampler,
    Progress,
    TrainStats,
    default_threads,
    fit,
    torch_threads,
)
from .hashgrid import check_aabb, padded_aabb

__all__ = [
    "ColourSpec",
    "KeyColour",
    "ResidualColour",
    "TrainStats",
    "colour_psnr",
    "padded_aabb",
    "train_key",
    "train_residual",
]

CHUNK = 65536  # Gaussians per chunk when embedding everything at once (bounds memory)
CALIB_POINTS = 8192  # Gaussians in the int8 calibration set (x CALIB_DIRS directions)
CALIB_DIRS = 4


# -- inputs ------------------------------------------------------------------------------
def _writable(a: np.ndarray) -> np.ndarray:
    """A C-contiguous float32 array torch can wrap: torch refuses read-only memory (a
    Gaussians record's arrays are read-only), so those are copied."""
    a = np.ascontiguousarray(a, np.float32)
    return a if a.flags.writeable else a.copy()


def _inputs(
    positions: np.ndarray, sh: np.ndarray, weights: np.ndarray | None
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    pos, coef = _writable(positions), _writable(sh)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"positions must be [N, 3], got {pos.shape}")
    if coef.ndim != 3 or coef.shape[0] != pos.shape[0] or coef.shape[2] != 3:
        raise ValueError(f"sh must be [N, K, 3] with N = {pos.shape[0]}, got {coef.shape}")
    if coef.shape[1] not in (1, 4, 9, 16):
        raise ValueError(f"sh must have K in 1, 4, 9, 16 coefficients, got {coef.shape[1]}")
    w = None
    if weights is not None:
        w = torch.from_numpy(_writable(weights).reshape(-1))
        if w.shape[0] != pos.shape[0] or not bool(torch.isfinite(w).all()) or w.min() < 0:
            raise ValueError("weights must be [N], finite and non-negative")
    return torch.from_numpy(pos), torch.from_numpy(coef), w


def _embed_all(
    spec: GridSpec, table: torch.Tensor, x01: torch.Tensor, backend: Backend = "numba"
) -> torch.Tensor:
    """Embeddings [N, L·F] of every point, in chunks, without autograd."""
    enc = _encoder(backend)
    with torch.no_grad():
        parts = [enc(spec, table, x01[a : a + CHUNK]) for a in range(0, len(x01), CHUNK)]
    return torch.cat(parts) if parts else torch.zeros(0, spec.embedding_dim)


def _act_ranges(
    spec: ColourSpec,
    params: dict[str, torch.Tensor],
    emb: torch.Tensor,  # [N, E]
    dirs: DirSampler,
    gen: torch.Generator,
) -> np.ndarray:
    """Per-tensor (min, max) of the MLP's inputs and activations [layers + 3, 2] on a
    calibration set of real embeddings (min-max calibration, as ORT's default)."""
    n = emb.shape[0]
    if n == 0:
        r = np.tile(np.array([[-1.0, 1.0]], np.float32), (spec.mlp.layers + 3, 1))
        return r
    idx = torch.randperm(n, generator=gen)[:CALIB_POINTS]
    dsh = mlpmod.sh_basis_torch(dirs.sample(idx, CALIB_DIRS, gen))
    with torch.no_grad():
        outs = mlpmod.layer_outputs(spec.mlp, params, emb[idx], dsh)
    ts = [emb[idx], dsh] + outs
    return np.array([[float(t.min()), float(t.max())] for t in ts], np.float32)


# -- training ----------------------------------------------------------------------------
Backend = Literal["numba", "torch"]


def _encoder(backend: Backend):
    """The hash encoding used in training: the numba kernels behind an autograd function
    (default, several times faster on CPU) or the pure-torch reference."""
    if backend == "numba":
        return hashgrid.encode_fast
    if backend == "torch":
        return hashgrid.encode
    raise ValueError(f"backend must be 'numba' or 'torch', got {backend!r}")


def train_key(
    spec: ColourSpec,
    positions: np.ndarray,  # [N, 3] key-frame positions
    sh: np.ndarray,  # [N, K, 3]
    *,
    aabb,
    iters: int,
    lr: float,
    batch: int,
    seed: int,
    view_dirs: np.ndarray | None = None,  # [V, 3] unit rig directions
    progress: Progress | None = None,
    view_origins: np.ndarray | None = None,  # [V, 3] rig camera centres
    weights: np.ndarray | None = None,  # [N] loss weights, e.g. opacity x projected size
    dirs_per_gaussian: int = 1,
    threads: int | None = None,
    init: KeyColour | None = None,
    eval_points: int = 20000,
    backend: Backend = "numba",
) -> KeyColour:
    """Train a key frame's big table and MLP on the Gaussians' own SH colours.

    ``batch`` counts (Gaussian, direction) pairs per step: ``batch // dirs_per_gaussian``
    Gaussians, each along ``dirs_per_gaussian`` directions. ``init`` warm-starts from another
    key's tables (e.g. the previous GOV's). The returned stats carry the per-Gaussian colour
    PSNR over random directions of (up to) ``eval_points`` Gaussians, on the fp16 table
    (``eval_points=0``: not measured, ``psnr_db`` None).
    """
    box = check_aabb(aabb)
    pos, coef, w = _inputs(positions, sh, weights)
    gen = torch.Generator().manual_seed(int(seed))
    with torch_threads(threads or default_threads()):
        x01 = hashgrid.normalise(pos, torch.from_numpy(_writable(box)))
        if init is not None:
            table = init.torch_table.clone()
            params = {k: v.clone() for k, v in init.torch_mlp.items()}
        else:
            table = hashgrid.init_table(spec.big, gen)
            params = mlpmod.init_mlp(spec.mlp, gen)
        table.requires_grad_(True)
        for p in params.values():
            p.requires_grad_(True)
        dirs = DirSampler(pos, view_dirs, view_origins)

        def embed(gidx: torch.Tensor) -> torch.Tensor:
            return _encoder(backend)(spec.big, table, x01[gidx])

        groups = [{"params": [table], "lr": lr}, {"params": list(params.values()), "lr": lr}]
        stats = None
        if pos.shape[0]:
            stats = fit(
                spec.mlp, embed, groups, params, coef, w, dirs,
                iters=iters, batch=batch, dirs_per_gaussian=dirs_per_gaussian,
                generator=gen, progress=progress,
            )  # fmt: skip
        big = table.detach().numpy().astype(np.float16)
        mlp_np = {k: v.detach().numpy().copy() for k, v in params.items()}
        emb = _embed_all(spec.big, torch.from_numpy(big.astype(np.float32)), x01)
        act = _act_ranges(spec, {k: torch.from_numpy(v) for k, v in mlp_np.items()}, emb, dirs, gen)
        key = KeyColour(big, mlp_np, box, act)
        if stats is not None:
            psnr = None
            if eval_points > 0:
                psnr = colour_psnr(spec, key, positions, sh, max_points=eval_points, seed=seed)
            object.__setattr__(key, "stats", _with_psnr(stats, psnr))
    return key


def train_residual(
    spec: ColourSpec,
    key: KeyColour,
    positions: np.ndarray,  # [N, 3] key-frame positions of this frame's Gaussians
    sh: np.ndarray,  # [N, K, 3] this frame's SH
    *,
    iters: int,
    lr: float,
    batch: int,
    seed: int,
    view_dirs: np.ndarray | None = None,  # [V, 3]
    progress: Progress | None = None,
    view_origins: np.ndarray | None = None,  # [V, 3]
    weights: np.ndarray | None = None,  # [N]
    dirs_per_gaussian: int = 1,
    threads: int | None = None,
    init: ResidualColour | None = None,
    eval_points: int = 20000,
    backend: Backend = "numba",
) -> ResidualColour:
    """Train a residual frame's tiny table (big table and MLP frozen) so that big + tiny
    embeddings reproduce this frame's SH colours at the key-frame positions. The tiny table
    starts at zero (the key frame's colours) unless ``init`` gives one (e.g. the previous
    residual's)."""
    pos, coef, w = _inputs(positions, sh, weights)
    gen = torch.Generator().manual_seed(int(seed))
    with torch_threads(threads or default_threads()):
        x01 = hashgrid.normalise(pos, torch.from_numpy(_writable(key.aabb)))
        emb_big = _embed_all(spec.big, key.torch_table, x01)
        if init is not None:
            tiny = init.torch_table.clone()
        else:
            tiny = hashgrid.init_table(spec.tiny, gen, zero=True)
        tiny.requires_grad_(True)
        params = key.torch_mlp  # frozen: no requires_grad

        def embed(gidx: torch.Tensor) -> torch.Tensor:
            return emb_big[gidx] + _encoder(backend)(spec.tiny, tiny, x01[gidx])

        stats = None
        if pos.shape[0]:
            stats = fit(
                spec.mlp, embed, [{"params": [tiny], "lr": lr}], params, coef, w,
                DirSampler(pos, view_dirs, view_origins),
                iters=iters, batch=batch, dirs_per_gaussian=dirs_per_gaussian,
                generator=gen, progress=progress,
            )  # fmt: skip
        res = ResidualColour(tiny.detach().numpy().astype(np.float16))
        if stats is not None:
            psnr = None
            if eval_points > 0:
                psnr = colour_psnr(
                    spec, key, positions, sh, residual=res, max_points=eval_points, seed=seed
                )
            object.__setattr__(res, "stats", _with_psnr(stats, psnr))
    return res


def _with_psnr(stats: TrainStats, psnr: float | None) -> TrainStats:
    return TrainStats(**{**asdict(stats), "psnr_db": psnr})


# -- evaluation --------------------------------------------------------------------------
def predict(
    spec: ColourSpec,
    key: KeyColour,
    positions: np.ndarray,  # [M, 3] key-frame positions
    dirs: np.ndarray,  # [M, 3] unit view directions
    residual: ResidualColour | None = None,
    backend: Backend = "numba",
) -> np.ndarray:
    """Colours [M, 3] through the training code path on the stored fp16 tables (with
    ``backend="torch"``, the pure-torch reference for the numba + onnxruntime decoder)."""
    pos = torch.from_numpy(_writable(positions))
    d = torch.from_numpy(_writable(dirs))
    x01 = hashgrid.normalise(pos, torch.from_numpy(_writable(key.aabb)))
    emb = _embed_all(spec.big, key.torch_table, x01, backend)
    if residual is not None:
        emb = emb + _embed_all(spec.tiny, residual.torch_table, x01, backend)
    with torch.no_grad():
        out = mlpmod.forward(spec.mlp, key.torch_mlp, emb, mlpmod.sh_basis_torch(d))
    return out.numpy()


def colour_psnr(
    spec: ColourSpec,
    key: KeyColour,
    positions: np.ndarray,  # [N, 3] key-frame positions
    sh: np.ndarray,  # [N, K, 3] target SH
    *,
    residual: ResidualColour | None = None,
    n_dirs: int = 4,
    max_points: int = 20000,
    seed: int = 0,
) -> float:
    """Per-Gaussian colour PSNR in dB: decoded colour vs the SH colour
    ``clamp(SH(d)·sh + 0.5, 0, 1)`` along ``n_dirs`` uniform random directions for each of
    (up to) ``max_points`` Gaussians (an even stride through the arrays), both clipped to
    [0, 1] as a display would. Not an image PSNR: no blending, no visibility."""
    n = positions.shape[0]
    if n == 0:
        return float("inf")
    idx = np.linspace(0, n - 1, min(n, max_points)).round().astype(np.int64)
    rng = np.random.default_rng(seed + 7919)
    d = rng.normal(size=(len(idx) * n_dirs, 3)).astype(np.float32)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rep = np.repeat(idx, n_dirs)
    pred = predict(spec, key, positions[rep], d, residual)
    sh_t = torch.from_numpy(_writable(sh[rep]))
    target = mlpmod.sh_colour_torch(sh_t, mlpmod.sh_basis_torch(torch.from_numpy(d))).numpy()
    mse = float(np.mean((np.clip(pred, 0, 1) - np.clip(target, 0, 1)) ** 2))
    return float("inf") if mse == 0 else float(-10.0 * np.log10(mse))
