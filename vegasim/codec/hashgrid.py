"""Multi-resolution hash encoding (Instant-NGP, Müller et al. 2022) in torch.

The layout and the arithmetic here are the contract that the fast numba lookup
(:mod:`vegasim.codec.colour_kernels`) and the tests' per-point reference follow:

- ``L`` levels of ``F`` features; growth ``b = exp((ln N_max - ln N_min) / (L - 1))``.
- Level resolution ``N_l = floor(N_min · b^l)`` (the Instant-NGP paper's Eq. 2; tcnn instead
  uses ``scale = N_min·b^l - 1``, ``res = ceil(scale) + 1`` and a half-cell offset). A level
  has ``N_l + 1`` grid vertices per axis at integer coordinates ``0..N_l``.
- A point ``x`` in ``[0, 1]^3`` maps to ``p = x · N_l``; its cell is ``i0 = min(floor(p), N_l - 1)``
  per axis (so ``x = 1`` falls in the last cell with weight 1 on its far corner) and its
  trilinear weights come from ``p - i0``.
- A level is *dense* when its ``(N_l + 1)^3`` vertices fit in the table size ``T``: vertex
  ``(x, y, z)`` lives at ``x + y·(N_l+1) + z·(N_l+1)^2``, and the level holds exactly
  ``(N_l + 1)^3`` entries. Otherwise it is *hashed* into ``T`` entries with
  ``(x·1 ⊕ y·2654435761 ⊕ z·805459861) mod T`` (the XOR taken on uint32, as tcnn does; ``T`` is
  a power of two, so ``mod T`` of the uint32 is the low bits of the exact integer XOR).
- All levels live in one flattened table ``[P, F]`` with per-level offsets, coarsest first; the
  embedding is level-major ``[l0f0, l0f1, l1f0, ...]`` (as tcnn's).

Positions are normalised to ``[0, 1]^3`` by an axis-aligned box (:func:`normalise`), values
outside clamped onto its faces.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
import torch

from .colour_spec import GridSpec, check_aabb  # noqa: F401  (re-exported)

PRIMES = (1, 2654435761, 805459861)  # tcnn's spatial-hash primes, one per axis
INIT_RANGE = 1e-4  # tcnn initialises hash features uniformly in +-1e-4


# -- normalisation -----------------------------------------------------------------------
def padded_aabb(
    positions: np.ndarray,  # [N, 3]
    pad: float = 0.02,
    cube: bool = False,
) -> np.ndarray:
    """A box around ``positions`` [2, 3] float32, grown by ``pad`` of its extent on each side
    (at least 1 mm half-extent per axis). The default is the scene's own per-axis bounds,
    which on the court preset trained 0.9 dB better than a cube: a flat scene gets finer
    cells across its thin axis. ``cube=True`` makes a cube about the same centre (cubic cells,
    as Instant-NGP's scene box)."""
    positions = np.asarray(positions, np.float64).reshape(-1, 3)
    if positions.shape[0] == 0:
        return np.array([[-1, -1, -1], [1, 1, 1]], np.float32)
    lo, hi = positions.min(0), positions.max(0)
    centre, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, 1e-3)
    if cube:
        half = np.full(3, half.max())
    half = half * (1 + 2 * pad)
    return np.stack([centre - half, centre + half]).astype(np.float32)


def normalise(positions: torch.Tensor, aabb: torch.Tensor) -> torch.Tensor:
    """Positions [B, 3] float32 into [0, 1]^3 by ``aabb`` [2, 3]: ``(p - lo) / (hi - lo)``,
    clamped. The numba lookup does the same float32 operations in the same order."""
    lo, ext = aabb[0], aabb[1] - aabb[0]
    return ((positions - lo) / ext).clamp_(0.0, 1.0)


# -- torch encoding ----------------------------------------------------------------------
@lru_cache(maxsize=16)
def _level_tensors(spec: GridSpec) -> dict[str, Any]:
    res = torch.tensor(spec.resolutions, dtype=torch.int64)
    k = sum(spec.dense)  # dense levels come first: resolution grows with the level
    return {
        "k": k,
        "res_f": res.to(torch.float32).view(1, -1, 1),  # [1, L, 1]
        "res_max": (res - 1).view(1, -1, 1),  # [1, L, 1]
        "stride": torch.stack([torch.ones_like(res), res + 1, (res + 1) ** 2], 1)[:k],  # [k, 3]
        "offset": torch.tensor(spec.offsets, dtype=torch.int64).view(1, -1, 1),  # [1, L, 1]
        "primes": torch.tensor(PRIMES, dtype=torch.int64),
        "step": torch.tensor([0, 1], dtype=torch.int64),
    }


def corners(spec: GridSpec, x01: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Table rows and trilinear weights of the 8 corners at every level, vectorised over
    levels: ``x01`` [B, 3] float32 in [0, 1] -> (rows int64 [B, L, 8], weights float32 [B, L, 8]).
    Corner ``c`` is ``(x0 + (c & 1), y0 + (c >> 1 & 1), z0 + (c >> 2 & 1))``.

    The index arithmetic is separable (per axis first, then an outer combination), and the
    dense and hashed levels are computed apart, which keeps every [B, L, 8] int64 temporary
    to one or two passes."""
    assert x01.ndim == 2 and x01.shape[1] == 3
    t = _level_tensors(spec)
    b, k = x01.shape[0], t["k"]
    p = x01[:, None, :] * t["res_f"]  # [B, L, 3]
    i0 = torch.minimum(p.floor().to(torch.int64), t["res_max"])  # [B, L, 3]
    frac = p - i0.to(torch.float32)
    w1 = torch.stack([1.0 - frac, frac], -1)  # [B, L, 3, 2] (axis, step)
    w = w1[:, :, 2, :, None, None] * w1[:, :, 1, None, :, None] * w1[:, :, 0, None, None, :]
    c = i0[..., None] + t["step"]  # [B, L, 3, 2] corner coordinate per axis and step
    parts = []
    if k:  # dense: x + y (N+1) + z (N+1)^2
        cd = c[:, :k] * t["stride"][None, :, :, None]  # [B, k, 3, 2]
        d = cd[:, :, 2, :, None, None] + cd[:, :, 1, None, :, None] + cd[:, :, 0, None, None, :]
        parts.append(d)
    if k < spec.levels:  # hashed: XOR of coordinate x prime, mod T (low bits)
        ch = c[:, k:] * t["primes"][None, None, :, None]  # [B, L-k, 3, 2]
        h = ch[:, :, 2, :, None, None] ^ ch[:, :, 1, None, :, None] ^ ch[:, :, 0, None, None, :]
        parts.append(h & (spec.table_size - 1))
    rows = torch.cat(parts, 1).reshape(b, spec.levels, 8) + t["offset"]
    return rows, w.reshape(b, spec.levels, 8)


def _as_pairs(table: torch.Tensor) -> torch.Tensor:
    """A [P, F] float32 table as [P] or [P, F/2] complex64 (F even): feature pairs move as
    one element, which makes CPU gathers and scatters 2-4x faster than on [P, F] rows, and
    complex addition is exactly featurewise addition."""
    c = torch.view_as_complex(table.view(table.shape[0], -1, 2))
    return c[:, 0] if c.shape[1] == 1 else c


class _Interp(torch.autograd.Function):
    """Weighted gather of corner features; the backward scatters into the table with
    ``scatter_add_`` (deterministic on CPU, and much faster there than the ``index_add_`` that
    ``index_select``'s own backward uses)."""

    @staticmethod
    def forward(ctx, table: torch.Tensor, rows: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        b, lv, _ = rows.shape
        f = table.shape[1]
        ctx.save_for_backward(rows, w)
        ctx.table_shape = table.shape
        flat = rows.reshape(-1)
        if f % 2 == 0 and table.is_contiguous():
            g = torch.view_as_real(_as_pairs(table).index_select(0, flat)).reshape(b, lv, 8, f)
        else:
            g = table.index_select(0, flat).view(b, lv, 8, f)
        return (g * w[..., None]).sum(2).reshape(b, lv * f)

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        rows, w = ctx.saved_tensors
        p, f = ctx.table_shape
        b, lv, _ = rows.shape
        gc = (w[..., None] * grad.reshape(b, lv, 1, f)).reshape(-1, f)  # [B·L·8, F]
        out = torch.zeros(p, f, dtype=grad.dtype)
        flat = rows.reshape(-1)
        if f % 2 == 0:
            src = _as_pairs(gc.contiguous())
            dst = _as_pairs(out)
            index = flat if src.ndim == 1 else flat[:, None].expand(-1, f // 2)
            dst.scatter_add_(0, index, src)
        else:
            index = (flat[:, None] * f + torch.arange(f)).reshape(-1)
            out.view(-1).scatter_add_(0, index, gc.reshape(-1))
        return out, None, None


def interpolate(table: torch.Tensor, rows: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """Embedding [B, L·F] from a flattened table [P, F] and :func:`corners`' rows and weights
    (differentiable in ``table``)."""
    return _Interp.apply(table, rows, w)


def encode(spec: GridSpec, table: torch.Tensor, x01: torch.Tensor) -> torch.Tensor:
    """The hash embedding [B, L·F] of points ``x01`` [B, 3] in [0, 1]^3 from ``table`` [P, F]."""
    assert table.shape == (spec.n_entries, spec.features)
    rows, w = corners(spec, x01)
    return interpolate(table, rows, w)


def init_table(spec: GridSpec, generator: torch.Generator, zero: bool = False) -> torch.Tensor:
    """A fresh fp32 master table [P, F]: uniform in +-1e-4 as tcnn, or zeros (a residual's tiny
    table starts at zero so that a residual frame starts from its key frame's colours)."""
    if zero:
        return torch.zeros(spec.n_entries, spec.features)
    t = torch.empty(spec.n_entries, spec.features)
    return t.uniform_(-INIT_RANGE, INIT_RANGE, generator=generator)


# -- fast path (numba kernels behind a torch autograd function) --------------------------
class _FastEncode(torch.autograd.Function):
    """:func:`encode` with the corner arithmetic, gather and scatter in numba
    (:mod:`vegasim.codec.colour_kernels`): on a 2-core CPU the torch version spends most of
    a training step in broadcast int64 temporaries; this one computes each corner in
    registers. Same result as :func:`encode` up to float32 summation order."""

    @staticmethod
    def forward(ctx, table: torch.Tensor, x01: torch.Tensor, spec: GridSpec) -> torch.Tensor:
        from . import colour_kernels as ck

        meta = _level_meta(spec)
        x = np.ascontiguousarray(x01.detach().numpy())
        t = table.detach()
        assert t.dtype == torch.float32 and t.is_contiguous()
        out = np.empty((x.shape[0], spec.embedding_dim), np.float32)
        ck.embed_unit(x, meta["res"], meta["dense"], meta["offset"], meta["mask"], t.numpy(), out)
        ctx.x = x
        ctx.spec = spec
        return torch.from_numpy(out)

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        from . import colour_kernels as ck

        spec: GridSpec = ctx.spec
        meta = _level_meta(spec)
        g = np.ascontiguousarray(grad.detach().numpy(), dtype=np.float32)
        out = torch.zeros(spec.n_entries, spec.features)
        ck.embed_grad(
            ctx.x, meta["res"], meta["dense"], meta["offset"], meta["mask"], g, out.numpy()
        )
        return out, None, None


@lru_cache(maxsize=16)
def _level_meta(spec: GridSpec) -> dict:
    meta: dict = spec.level_arrays()
    meta["mask"] = np.int64(spec.table_size - 1)
    return meta


def encode_fast(spec: GridSpec, table: torch.Tensor, x01: torch.Tensor) -> torch.Tensor:
    """:func:`encode` through the numba kernels (differentiable in ``table``)."""
    assert table.shape == (spec.n_entries, spec.features)
    return _FastEncode.apply(table, x01, spec)
