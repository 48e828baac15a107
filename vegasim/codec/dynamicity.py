"""Object dynamicity (paper §5.3, Eq. 2-4; §10): which objects residual frames must store.

Two measures of how much an object moves between a GOV's key frame and its first residual
frame, normalised and thresholded the same way:

- ``gradient`` (the paper's): start the residual frame's non-colour parameters at the key
  frame's and run K optimisation steps against ground-truth images of the residual frame,
  cycling through the training rig's views, with the loss ``0.8·MSE + 0.2·(1 − SSIM)``
  (Eq. 2). ``m(g)`` is the mean over the K steps of the L2 norm of the loss gradient with
  respect to Gaussian g's parameters of one attribute (Eq. 3), ``M(O)`` the mean of ``m`` over
  the object's Gaussians. Parameters are those 3DGS optimises: means, raw quaternions,
  log-scales, logit opacities; colour (SH) is held at the key frame's and never differentiated
  (§10: lighting changes go to colour, not to motion). The steps are gradient descent
  normalised per attribute so that the most wrong Gaussian moves by the 3DGS learning rate;
  Adam (3DGS's optimiser) is not used because its per-parameter normalisation gives
  rounding-level gradients full-size steps, after which untouched background Gaussians carry
  large gradients of the optimiser's own making (on ``court`` it ranked the floor above every
  player).
- ``gradient-pixel``: as ``gradient``, but each Gaussian's gradient norms are divided by its
  blend weight ``W(g) = Σ_pixels α·T`` (its on-screen footprint, from the same renders) before
  the mean over the object: a gradient per pixel of influence. Large background splats that
  border a mover collect large gradients from the few pixels the mover covered or uncovered;
  per pixel, those are small beside the mover's own. On ``court`` Eq. 3 ranks the floor above
  two players and on the real scene the unlabelled splats above both movers; this variant
  puts them at 0.06 and 0.04 (docs/benchmarks/encode.md). Not the paper's Eq. 3.
- ``displacement`` (fast, no rendering): ``M(O)`` is the mean over the object's Gaussians of
  the L2 norm of the attribute's change from the key frame (quaternions sign-invariant).

Normalisation (Eq. 4, per attribute, then combined): ``dyn_a(O) = M_a(O) / max_O M_a(O)``;
for ``gradient``, ``dyn(O)`` is the mean of ``dyn_a(O)`` over the attributes whose maximum is
not zero, as the paper says (an attribute that no object changes says nothing about motion;
with gradients all four are non-zero as soon as anything moves, since any motion changes the
image every attribute is differentiated through). For ``displacement`` it is the *maximum*
over the attributes: a rigid translation changes the means only, so under the mean a
translating object could never pass 0.5 while another object rotates. Where nothing moves
(every maximum zero) every object is static: ``dyn = 0``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..camera import Camera
from ..gaussians import Gaussians

log = logging.getLogger(__name__)

ATTRS = ("means", "quats", "scales", "opacities")
LOSS_MSE, LOSS_SSIM = 0.8, 0.2  # α, β of Eq. 2
# Learning rates of the 3DGS reference (position scaled by the scene's extent): the largest
# per-Gaussian step of each attribute in the K residual-frame steps.
LR = {"means": 1.6e-4, "quats": 1e-3, "scales": 5e-3, "opacities": 5e-2}
NOISE_MSE = 1e-9
"""Where the key frame, rendered with the fast renderer, matches every target view to this MSE
(on [0, 1] images), the frame is taken as identical to the key frame and every object as
static. (Checked before optimising, so that rounding-level gradients are never stepped on.)"""
SCALE_FLOOR = 1e-8
W_FLOOR = 1e-4
"""Blend weights (pixels' worth of α·T) below this count as unseen in ``gradient-pixel``: a
Gaussian that covers a ten-thousandth of a pixel has no gradient worth dividing."""


@dataclass(frozen=True)
class Dynamicity:
    """Dynamicity of every object of one GOV (arrays aligned with ``object_ids``)."""

    method: str
    object_ids: tuple[int, ...]
    raw: dict[str, np.ndarray]  # attr -> [O] M_a(O), unnormalised
    per_attr: dict[str, np.ndarray]  # attr -> [O] dyn_a(O) in [0, 1]
    dyn: np.ndarray  # [O] dyn(O) in [0, 1]

    def dynamic(self, threshold: float) -> tuple[int, ...]:
        """Ids of the objects with ``dyn > threshold`` (Eq. 4)."""
        return tuple(o for o, d in zip(self.object_ids, self.dyn) if d > threshold)

    def as_dict(self) -> dict[int, float]:
        return {o: float(d) for o, d in zip(self.object_ids, self.dyn)}

    @staticmethod
    def static(object_ids: Sequence[int], method: str) -> Dynamicity:
        """Every object static (e.g. a GOV without residual frames)."""
        z = np.zeros(len(object_ids))
        return Dynamicity(
            method, tuple(object_ids), {a: z for a in ATTRS}, {a: z for a in ATTRS}, z
        )


def normalise(
    method: str, object_ids: Sequence[int], raw: dict[str, np.ndarray], combine: str = "mean"
) -> Dynamicity:
    """Eq. 4 per attribute, then the mean (or ``combine="max"``, the maximum) over the
    attributes that something changes."""
    per: dict[str, np.ndarray] = {}
    used = []
    for a in ATTRS:
        r = np.asarray(raw[a], np.float64)
        mx = float(r.max()) if r.size else 0.0
        per[a] = r / mx if mx > 0 else np.zeros_like(r)
        if mx > 0:
            used.append(a)
    if not used:
        dyn = np.zeros(len(object_ids))
    elif combine == "max":
        dyn = np.max([per[a] for a in used], axis=0)
    else:
        dyn = np.mean([per[a] for a in used], axis=0)
    return Dynamicity(
        method,
        tuple(int(o) for o in object_ids),
        {a: np.asarray(raw[a], np.float64) for a in ATTRS},
        per,
        dyn,
    )


def _object_means(values: np.ndarray, object_ids: np.ndarray, ids: Sequence[int]) -> np.ndarray:
    """Mean of per-Gaussian ``values`` [N] over each object's Gaussians -> [O]."""
    sums = np.zeros(len(ids))
    counts = np.zeros(len(ids))
    pos = {int(o): i for i, o in enumerate(ids)}
    idx = (
        np.array([pos[int(o)] for o in object_ids], np.int64)
        if len(object_ids)
        else np.zeros(0, np.int64)
    )
    np.add.at(sums, idx, values.astype(np.float64))
    np.add.at(counts, idx, 1.0)
    return np.divide(sums, counts, out=np.zeros_like(sums), where=counts > 0)


# -- displacement ------------------------------------------------------------------------
def displacement_dynamicity(
    key: Gaussians, frame: Gaussians, object_ids: Sequence[int]
) -> Dynamicity:
    """Dynamicity from the attributes' change between the key frame and ``frame`` (same
    Gaussians in the same order, as the scene contract guarantees)."""
    if key.n != frame.n or not np.array_equal(key.object_ids, frame.object_ids):
        raise ValueError("key and frame must hold the same Gaussians in the same order")
    dq = np.minimum(
        np.linalg.norm(frame.quats - key.quats, axis=1),
        np.linalg.norm(frame.quats + key.quats, axis=1),
    )
    per_g = {
        "means": np.linalg.norm(frame.means - key.means, axis=1),
        "quats": dq,
        "scales": np.linalg.norm(frame.scales - key.scales, axis=1),
        "opacities": np.abs(frame.opacities - key.opacities),
    }
    raw = {a: _object_means(v, key.object_ids, object_ids) for a, v in per_g.items()}
    return normalise("displacement", object_ids, raw, combine="max")


# -- differentiable SSIM -----------------------------------------------------------------
def gaussian_window(size: int = 11, sigma: float = 1.5) -> np.ndarray:
    """The normalised 1-D Gaussian window of SSIM (Wang et al. 2004; 3DGS's ``ssim``)."""
    x = np.arange(size, dtype=np.float64) - (size - 1) / 2
    w = np.exp(-(x**2) / (2 * sigma**2))
    return w / w.sum()


def ssim_torch(img: Any, ref: Any, *, size: int = 11, sigma: float = 1.5) -> Any:
    """Differentiable mean SSIM of two [H, W, 3] torch images in [0, 1].

    11x11 Gaussian window (σ = 1.5), C1 = 0.01², C2 = 0.03², population variances, averaged
    over the *valid* window positions (no padding). That equals scikit-image's
    ``structural_similarity(gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
    data_range=1, channel_axis=-1)`` (which crops the 5-pixel border it padded), the metric
    :func:`vegasim.render.metrics.ssim` reports; the tests check the two agree.
    """
    import torch
    import torch.nn.functional as F

    if img.shape != ref.shape or img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(
            f"expected two [H, W, 3] images, got {tuple(img.shape)} and {tuple(ref.shape)}"
        )
    if img.shape[0] < size or img.shape[1] < size:
        raise ValueError(f"images must be at least {size}x{size} for SSIM")
    w1 = torch.as_tensor(gaussian_window(size, sigma), dtype=img.dtype)
    win = (w1[:, None] * w1[None, :]).expand(3, 1, size, size).contiguous()
    x = img.permute(2, 0, 1)[None]
    y = ref.permute(2, 0, 1)[None]

    def filt(t: Any) -> Any:
        return F.conv2d(t, win, groups=3)

    mx, my = filt(x), filt(y)
    sxx = filt(x * x) - mx * mx
    syy = filt(y * y) - my * my
    sxy = filt(x * y) - mx * my
    c1, c2 = 0.01**2, 0.03**2
    s = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))
    return s.mean()


def photometric_loss(img: Any, ref: Any) -> Any:
    """Eq. 2: ``0.8·MSE + 0.2·(1 − SSIM)`` of [H, W, 3] torch images."""
    mse = ((img - ref) ** 2).mean()
    return LOSS_MSE * mse + LOSS_SSIM * (1.0 - ssim_torch(img, ref))


# -- gradient ----------------------------------------------------------------------------
DiffRender = Callable[..., Any]
"""``render(means, quats, scales, opacities, sh, camera, background) -> image [H, W, 3]``
(torch, differentiable in the first four)."""


def _default_render() -> DiffRender:
    from ..render.torch_twin import render_torch

    def run(means, quats, scales, opacities, sh, camera, background):
        out = render_torch(means, quats, scales, opacities, sh, camera, background)
        return getattr(out, "image", out)

    return run


def gradient_dynamicity(
    key: Gaussians,
    targets: Sequence[np.ndarray],  # V x [H, W, 3] ground truth of the residual frame
    cameras: Sequence[Camera],  # V cameras matching the targets
    object_ids: Sequence[int],
    *,
    iters: int,
    background: Sequence[float] = (0.0, 0.0, 0.0),
    extent: float = 1.0,
    render: DiffRender | None = None,
    progress: Callable[[int], None] | None = None,
    threads: int | None = None,
    per_pixel: bool = False,
) -> Dynamicity:
    """Eq. 2-4 dynamicity (module docstring): K = ``iters`` gradient steps on the residual
    frame's non-colour parameters, starting at the key frame's, view ``k mod V`` at step k.

    :param extent: the scene's spatial extent, scaling the position learning rate as 3DGS does.
    :param render: a differentiable renderer (default: :func:`vegasim.render.torch_twin.render_torch`).
    :param per_pixel: the ``gradient-pixel`` variant (module docstring).
    """
    import torch

    from ..render.common import eval_sh

    method = "gradient-pixel" if per_pixel else "gradient"
    if len(targets) != len(cameras) or not targets:
        raise ValueError("gradient_dynamicity needs one target image per camera (at least one)")
    render = render or _default_render()
    old_threads = torch.get_num_threads()
    if threads:
        torch.set_num_threads(threads)
    try:
        means = torch.tensor(key.means, dtype=torch.float32, requires_grad=True)
        quats = torch.tensor(key.quats, dtype=torch.float32, requires_grad=True)
        log_s = torch.tensor(
            np.log(np.maximum(key.scales, SCALE_FLOOR)), dtype=torch.float32, requires_grad=True
        )
        op = np.clip(key.opacities.astype(np.float64), 1e-6, 1 - 1e-6)
        logit_o = torch.tensor(np.log(op / (1 - op)), dtype=torch.float32, requires_grad=True)
        params = {"means": means, "quats": quats, "scales": log_s, "opacities": logit_o}
        sh = torch.tensor(key.sh, dtype=torch.float32)
        lrs = {
            "means": LR["means"] * extent,
            "quats": LR["quats"],
            "scales": LR["scales"],
            "opacities": LR["opacities"],
        }
        tgt = [
            torch.from_numpy(np.clip(np.ascontiguousarray(t, np.float32), 0, 1)) for t in targets
        ]
        used = sorted({k % len(cameras) for k in range(iters)})
        if (
            _max_mse_fast(key, [cameras[v] for v in used], [targets[v] for v in used], background)
            < NOISE_MSE
        ):
            log.info("dynamicity: the frame matches its key frame in every view: all static")
            return Dynamicity.static(object_ids, method)
        acc = {a: np.zeros(key.n) for a in ATTRS}
        for k in range(iters):
            v = k % len(cameras)
            for p in params.values():
                p.grad = None
            q = quats / quats.norm(dim=1, keepdim=True).clamp_min(1e-12)
            if per_pixel:
                # Colours as a leaf: d(sum of the image)/d(colour) is each Gaussian's blend weight.
                cam_pos = torch.tensor(np.array(cameras[v].position, np.float32))
                d = means - cam_pos
                d = d / d.norm(dim=1, keepdim=True).clamp_min(1e-12)
                colours = (eval_sh(sh, d) + 0.5).clamp_min(0.0)
                offset = torch.zeros_like(colours, requires_grad=True)
                raw = render(
                    means,
                    q,
                    log_s.exp(),
                    torch.sigmoid(logit_o),
                    colours + offset,
                    cameras[v],
                    background,
                )
                (w,) = torch.autograd.grad(raw.sum(), [offset], retain_graph=True)
                weight_v = w.detach().double().mean(dim=1).numpy()
            else:
                raw = render(
                    means, q, log_s.exp(), torch.sigmoid(logit_o), sh, cameras[v], background
                )
            loss = photometric_loss(raw.clamp(0.0, 1.0), tgt[v])
            loss.backward()
            with torch.no_grad():
                for a, p in params.items():
                    if p.grad is None:
                        continue
                    gn = p.grad.double().reshape(key.n, -1).norm(dim=1)
                    if per_pixel:
                        acc[a] += np.where(
                            weight_v > W_FLOOR, gn.numpy() / np.maximum(weight_v, W_FLOOR), 0.0
                        )
                    else:
                        acc[a] += gn.numpy()
                    # Globally normalised gradient step: the most wrong Gaussian moves by the
                    # 3DGS learning rate, the others in proportion to their gradient. (Adam's
                    # per-parameter normalisation would give rounding-level gradients
                    # full-size steps, and what those steps break would read as motion.)
                    top = float(gn.max())
                    if top > 0:
                        p -= (lrs[a] / top) * p.grad
            if progress is not None:
                progress(1)
        raw = {a: _object_means(acc[a] / iters, key.object_ids, object_ids) for a in ATTRS}
        return normalise(method, object_ids, raw)
    finally:
        torch.set_num_threads(old_threads)


def _max_mse_fast(
    key: Gaussians,
    cameras: Sequence[Camera],
    targets: Sequence[np.ndarray],
    background: Sequence[float],
) -> float:
    """Largest MSE over the views between the key frame (fast renderer) and the targets."""
    from ..render import render

    worst = 0.0
    for cam, t in zip(cameras, targets):
        img = np.clip(render(key, cam, background=background).image, 0, 1)
        worst = max(worst, float(np.mean((img - np.clip(t, 0, 1)) ** 2)))
    return worst


# -- comparing the two -------------------------------------------------------------------
def ranks(x: np.ndarray) -> np.ndarray:
    """Ranks from 1, ties given their average rank."""
    x = np.asarray(x, np.float64)
    order = np.argsort(x, kind="stable")
    r = np.empty(len(x))
    r[order] = np.arange(1, len(x) + 1)
    for v in np.unique(x):
        m = x == v
        if m.sum() > 1:
            r[m] = r[m].mean()
    return r


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman rank correlation (Pearson of average ranks); NaN when either is constant."""
    ra, rb = ranks(a), ranks(b)
    if len(ra) < 2 or np.ptp(ra) == 0 or np.ptp(rb) == 0:
        return math.nan
    ra -= ra.mean()
    rb -= rb.mean()
    return float((ra @ rb) / math.sqrt((ra @ ra) * (rb @ rb)))
