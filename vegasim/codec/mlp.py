"""The colour MLP and the SH view-direction encoding it takes.

The network maps ``[embedding (L·F) | SH_3(view direction) (16)]`` through ``layers`` hidden
ReLU layers of ``hidden`` units to RGB. With the paper's sizes that is 48 -> 64 -> 64 -> 3,
7,491 fp32 parameters (0.03 MB).

Weights are stored ``[in, out]`` (``x @ W + b``, the ONNX ``MatMul``/``Gemm`` layout) under the
names ``w0, b0, w1, b1, ...``; the first layer's weight is split by rows into its embedding
part and its direction part at use, so that a batch of G Gaussians seen along D directions
each pays the embedding product once per Gaussian, not once per pair.

Output activation (:attr:`MLPSpec.activation`): ``"relu"``, the default (3DGS-style:
``max(z + 0.5, 0)``, unbounded above; the 0.5 is folded into the last bias so the stored
network is plain ``relu(x @ W + b)``), or ``"sigmoid"`` (colours in (0, 1), as Instant-NGP).
ReLU trained to a higher colour PSNR in the same steps, by far so on residual frames, where a
sigmoid's saturation asks the tiny table for large embedding changes (docs/codec-colour.md).

The direction encoding is the real SH basis of degree 3 with the constants, order and signs
of 3DGS's ``eval_sh`` (:mod:`vegasim.render.common`), evaluated on the unit direction from
the camera centre to the Gaussian, so a Gaussian's SH colour is exactly
``sh_basis(d) @ sh + 0.5``.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ..render.common import SH_C0, SH_C1, SH_C2, SH_C3
from .colour_spec import SH_DIM, Activation, MLPSpec  # noqa: F401  (re-exported)


def init_mlp(spec: MLPSpec, generator: torch.Generator) -> dict[str, torch.Tensor]:
    """Fresh parameters with torch ``nn.Linear``'s default init (uniform in +-1/sqrt(fan_in))."""
    params: dict[str, torch.Tensor] = {}
    for i, (n_in, n_out) in enumerate(spec.shapes):
        bound = 1.0 / math.sqrt(n_in)
        params[f"w{i}"] = torch.empty(n_in, n_out).uniform_(-bound, bound, generator=generator)
        params[f"b{i}"] = torch.empty(n_out).uniform_(-bound, bound, generator=generator)
    if spec.activation == "relu":
        params[f"b{len(spec.shapes) - 1}"] += 0.5  # the 3DGS "+0.5", folded into the bias
    return params


def layer_outputs(
    spec: MLPSpec,
    params: dict[str, torch.Tensor],
    emb: torch.Tensor,  # [G, E]
    dsh: torch.Tensor,  # [G * D, 16]
) -> list[torch.Tensor]:
    """Every hidden layer's output (after ReLU) and the last layer's pre-activation, each
    [G·D, width], for G embeddings each seen along D directions (``dsh`` grouped by embedding
    row: rows ``g·D .. g·D + D - 1`` belong to embedding ``g``). The int8 export calibrates
    its per-tensor scales on these."""
    g, e = emb.shape
    assert e == spec.n_embedding and dsh.shape[1] == SH_DIM and dsh.shape[0] % max(g, 1) == 0
    d = dsh.shape[0] // max(g, 1)
    w0 = params["w0"]
    h = (emb @ w0[:e])[:, None, :] + (dsh @ w0[e:]).view(g, d, -1) + params["b0"]
    n = len(spec.shapes)
    h = h.view(g * d, -1)
    outs = []
    for i in range(1, n):
        h = torch.relu(h)
        outs.append(h)
        h = h @ params[f"w{i}"] + params[f"b{i}"]
    outs.append(h)
    return outs


def activate(spec: MLPSpec, z: torch.Tensor) -> torch.Tensor:
    """The output activation on the last layer's pre-activation ``z``."""
    return torch.sigmoid(z) if spec.activation == "sigmoid" else torch.relu(z)


def forward(
    spec: MLPSpec,
    params: dict[str, torch.Tensor],
    emb: torch.Tensor,  # [G, E]
    dsh: torch.Tensor,  # [G * D, 16]
) -> torch.Tensor:
    """RGB [G·D, 3] (see :func:`layer_outputs` for the grouping)."""
    return activate(spec, layer_outputs(spec, params, emb, dsh)[-1])


# -- SH direction encoding ---------------------------------------------------------------
def _basis_terms(x, y, z, one):
    """The 16 basis values of 3DGS's eval_sh, written once for numpy and torch."""
    xx, yy, zz = x * x, y * y, z * z
    return [
        one * SH_C0,
        -SH_C1 * y,
        SH_C1 * z,
        -SH_C1 * x,
        SH_C2[0] * x * y,
        SH_C2[1] * y * z,
        SH_C2[2] * (2.0 * zz - xx - yy),
        SH_C2[3] * x * z,
        SH_C2[4] * (xx - yy),
        SH_C3[0] * y * (3.0 * xx - yy),
        SH_C3[1] * x * y * z,
        SH_C3[2] * y * (4.0 * zz - xx - yy),
        SH_C3[3] * z * (2.0 * zz - 3.0 * xx - 3.0 * yy),
        SH_C3[4] * x * (4.0 * zz - xx - yy),
        SH_C3[5] * z * (xx - yy),
        SH_C3[6] * x * (xx - 3.0 * yy),
    ]


def sh_basis_torch(dirs: torch.Tensor) -> torch.Tensor:
    """Degree-3 SH basis [M, 16] at unit directions ``dirs`` [M, 3] (float32)."""
    x, y, z = dirs.unbind(1)
    return torch.stack(_basis_terms(x, y, z, torch.ones_like(x)), dim=1)


def sh_basis_numpy(dirs: np.ndarray) -> np.ndarray:
    """Degree-3 SH basis [M, 16] float32 at unit directions ``dirs`` [M, 3]."""
    d = np.asarray(dirs, np.float32)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    return np.stack(_basis_terms(x, y, z, np.ones_like(x)), axis=1).astype(np.float32)


def sh_colour_torch(sh: torch.Tensor, basis: torch.Tensor) -> torch.Tensor:
    """3DGS colour ``max(basis · sh + 0.5, 0)`` [M, 3] from coefficients ``sh`` [M, K, 3] and
    the basis [M, 16] (its first K columns are used: lower SH degrees work too)."""
    k = sh.shape[1]
    return torch.clamp_min(torch.einsum("mk,mkc->mc", basis[:, :k], sh) + 0.5, 0.0)
