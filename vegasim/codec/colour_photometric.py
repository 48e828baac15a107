"""Optional photometric fine-tune of a key frame's colour through the differentiable
rasterizer (:func:`vegasim.render.torch_twin.render_torch`).

The paper trains its hash tables and MLP from captured images; vegasim's main training
(:func:`vegasim.codec.colour.train_key`) regresses each Gaussian's own SH colour instead,
which is fast but blind to what a view actually shows (occluded Gaussians count as much as
visible ones; blending is ignored). This fine-tune closes that gap on the views given: each
step renders one camera with the colours the codec decodes for it and descends the image MSE
against a target image (by default the uncompressed Gaussians' own render, the ground truth),
updating the big table and the MLP.

It is expensive: every step decodes all N Gaussians and rasterizes a full view with
autograd, so it suits small objects and reduced-resolution cameras, not a 250K-Gaussian
scene within the encoder's per-frame budget (docs/codec-colour.md).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ..camera import Camera
from ..gaussians import Gaussians
from . import hashgrid
from . import mlp as mlpmod
from .colour import ColourSpec, KeyColour, _act_ranges, _embed_all, _writable
from .colour_train import DirSampler, default_threads, torch_threads


@dataclass(frozen=True)
class PhotometricStats:
    """What a fine-tune did: image PSNR over the given views before and after (dB, images
    clipped to [0, 1]), the steps and the seconds."""

    iters: int
    seconds: float
    psnr_before_db: float
    psnr_after_db: float


def _view_dirs(means: torch.Tensor, cam: Camera) -> torch.Tensor:
    """Unit directions [N, 3] from the camera centre to each Gaussian (what SH is evaluated
    on)."""
    d = means - torch.tensor(np.asarray(cam.position, np.float32))
    return d / d.norm(dim=1, keepdim=True).clamp_min(1e-12)


def finetune_key(
    spec: ColourSpec,
    key: KeyColour,
    gaussians: Gaussians,
    cameras: Sequence[Camera],
    *,
    iters: int,
    lr: float,
    seed: int,
    targets: np.ndarray | None = None,  # [V, H, W, 3] float32
    positions: np.ndarray | None = None,  # [N, 3] key-frame positions (default: the means)
    background: Sequence[float] = (0.0, 0.0, 0.0),
    threads: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[KeyColour, PhotometricStats]:
    """Fine-tune ``key``'s big table and MLP on rendered views of ``gaussians``.

    Each step draws one of ``cameras`` (seeded), decodes every Gaussian's colour for that
    view, renders with the torch twin and takes an Adam step on the image MSE against
    ``targets[v]`` (default: ``gaussians`` rendered with their own SH). Returns the new key
    (fp16 table, recalibrated int8 ranges) and the image PSNR before and after.
    """
    from ..render import render
    from ..render.torch_twin import render_torch

    if not cameras:
        raise ValueError("finetune_key needs at least one camera")
    t0 = time.perf_counter()
    gen = torch.Generator().manual_seed(int(seed))
    with torch_threads(threads or default_threads()):
        if targets is None:
            targets = np.stack([render(gaussians, c, background=background).image for c in cameras])
        tgt = torch.from_numpy(_writable(targets))
        assert tgt.shape[0] == len(cameras)
        means = torch.from_numpy(_writable(gaussians.means))
        quats = torch.from_numpy(_writable(gaussians.quats))
        scales = torch.from_numpy(_writable(gaussians.scales))
        opac = torch.from_numpy(_writable(gaussians.opacities))
        pos = means if positions is None else torch.from_numpy(_writable(positions))
        x01 = hashgrid.normalise(pos, torch.from_numpy(_writable(key.aabb)))
        table = key.torch_table.clone().requires_grad_(True)
        params = {k: v.clone().requires_grad_(True) for k, v in key.torch_mlp.items()}

        def view(v: int, grad: bool) -> torch.Tensor:
            with torch.set_grad_enabled(grad):
                emb = hashgrid.encode_fast(spec.big, table, x01)
                dsh = mlpmod.sh_basis_torch(_view_dirs(means, cameras[v]))
                rgb = mlpmod.forward(spec.mlp, params, emb, dsh)
                return render_torch(means, quats, scales, opac, rgb, cameras[v], background)

        def psnr() -> float:
            mse = np.mean([
                float((view(v, False).clamp(0, 1) - tgt[v].clamp(0, 1)).square().mean())
                for v in range(len(cameras))
            ])  # fmt: skip
            return float("inf") if mse == 0 else float(-10 * np.log10(mse))

        before = psnr()
        opt = torch.optim.Adam([table, *params.values()], lr=lr, betas=(0.9, 0.99), eps=1e-15)
        for step in range(iters):
            v = int(torch.randint(0, len(cameras), (1,), generator=gen))
            loss = (view(v, True) - tgt[v]).square().mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if progress is not None:
                progress(step + 1, iters)
        big = table.detach().numpy().astype(np.float16)
        mlp_np = {k: p.detach().numpy().copy() for k, p in params.items()}
        emb_all = _embed_all(spec.big, torch.from_numpy(big.astype(np.float32)), x01)
        mlp_t = {k: torch.from_numpy(p) for k, p in mlp_np.items()}
        act = _act_ranges(spec, mlp_t, emb_all, DirSampler(pos, None, None), gen)
        out = KeyColour(big, mlp_np, key.aabb.copy(), act)
        table = out.torch_table
        params = out.torch_mlp
        after = psnr()
    return out, PhotometricStats(iters, time.perf_counter() - t0, before, after)
