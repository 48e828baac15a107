"""The training loop behind :func:`vegasim.codec.colour.train_key` and ``train_residual``.

Supervision is per Gaussian: each step draws G Gaussians (an epoch-wise permutation, so every
Gaussian is seen once per epoch) and D view directions for each, and regresses the MLP's
colour on the Gaussian's own 3DGS colour along those directions,
``clamp(SH(d)·sh + 0.5, 0)`` (also clamped at 1 under a sigmoid output, which cannot exceed it).
Adam with Instant-NGP's settings (β = 0.9, 0.99, ε = 1e-15) and an exponential decay of the
learning rate to a tenth over the run. Everything random comes from one ``torch.Generator``
seeded by the caller, and every op used is deterministic on CPU, so the same inputs, seed and
thread count give byte-identical tables.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import torch

from .._jit import default_threads  # noqa: F401  (re-exported: the encoder's callers use it)
from . import mlp as mlpmod
from .mlp import MLPSpec

Progress = Callable[[int, int], None]
UNIFORM_FRACTION = 0.25  # share of uniform directions mixed into a rig-biased distribution
DIR_JITTER = 0.25  # std of the Gaussian jitter added to rig directions (then renormalised)
LR_FINAL = 0.1  # the learning rate decays exponentially to this fraction of its start


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run a block with ``n`` torch intra-op threads and ``n`` numba threads (capped at
    numba's pool), restoring the caller's settings."""
    from .._jit import numba_threads  # the shared numba set-up (on-disk cache)

    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        with numba_threads(n):
            yield
    finally:
        torch.set_num_threads(old)


class GaussianSampler:
    """Batches of Gaussian indices: an epoch-wise permutation cut into chunks of ``g``."""

    def __init__(self, n: int, g: int, generator: torch.Generator) -> None:
        self.n, self.g, self.gen = n, min(g, n), generator
        self.perm = torch.randperm(n, generator=generator)
        self.pos = 0

    def next(self) -> torch.Tensor:
        """The next batch [g] int64."""
        if self.pos + self.g > self.n:
            self.perm = torch.randperm(self.n, generator=self.gen)
            self.pos = 0
        # Sorted within the batch: Gaussians are stored object by object, so ascending
        # indices visit the hash table with better locality (about 15% off the lookup).
        out = self.perm[self.pos : self.pos + self.g].sort().values
        self.pos += self.g
        return out


class DirSampler:
    """Unit view directions (camera centre -> Gaussian, as SH is evaluated on).

    With neither ``view_dirs`` nor ``view_origins``: uniform on the sphere. With rig directions
    [V, 3] (unit, world) or rig camera centres [V, 3] (the direction then runs from the centre
    to each Gaussian): a random rig direction jittered by :data:`DIR_JITTER` and renormalised,
    with :data:`UNIFORM_FRACTION` of the samples uniform so that views between and beyond the
    rig's are not left untrained.
    """

    def __init__(
        self,
        positions: torch.Tensor,  # [N, 3]
        view_dirs: np.ndarray | None,  # [V, 3]
        view_origins: np.ndarray | None,  # [V, 3]
    ) -> None:
        self.positions = positions
        self.dirs = None if view_dirs is None else _unit(torch.as_tensor(view_dirs).float())
        self.origins = None if view_origins is None else torch.as_tensor(view_origins).float()

    @property
    def biased(self) -> bool:
        return self.dirs is not None or self.origins is not None

    def sample(self, gidx: torch.Tensor, d: int, gen: torch.Generator) -> torch.Tensor:
        """Directions [G·D, 3], grouped by Gaussian (D consecutive rows per index in ``gidx``)."""
        m = gidx.shape[0] * d
        uni = _unit(torch.randn(m, 3, generator=gen))
        if not self.biased:
            return uni
        if self.origins is not None:
            pick = torch.randint(0, self.origins.shape[0], (m,), generator=gen)
            rig = self.positions[gidx].repeat_interleave(d, 0) - self.origins[pick]
            rig = _unit(rig)
        else:
            assert self.dirs is not None  # biased
            pick = torch.randint(0, self.dirs.shape[0], (m,), generator=gen)
            rig = self.dirs[pick]
        rig = _unit(rig + DIR_JITTER * torch.randn(m, 3, generator=gen))
        take_uni = torch.rand(m, generator=gen) < UNIFORM_FRACTION
        return torch.where(take_uni[:, None], uni, rig)


def _unit(v: torch.Tensor) -> torch.Tensor:
    return v / v.norm(dim=1, keepdim=True).clamp_min(1e-12)


def targets(
    mlp_spec: MLPSpec,
    sh: torch.Tensor,  # [G, K, 3]
    dsh: torch.Tensor,  # [G * D, 16]
) -> torch.Tensor:
    """The supervision colour [G·D, 3] of each (Gaussian, direction) pair."""
    g, k, _ = sh.shape
    d = dsh.shape[0] // max(g, 1)
    rgb = torch.einsum("gdk,gkc->gdc", dsh.view(g, d, -1)[:, :, :k], sh) + 0.5
    rgb = rgb.clamp(0.0, 1.0) if mlp_spec.activation == "sigmoid" else rgb.clamp_min(0.0)
    return rgb.reshape(g * d, 3)


@dataclass(frozen=True)
class TrainStats:
    """What one training run did. ``loss_*`` are the weighted MSE of colours in [0, 1];
    ``psnr_db`` is filled by the caller (evaluated on the fp16 tables as stored).
    ``cpu_seconds`` is the process's CPU time over the loop (all threads): on a shared,
    oversubscribed machine it is a steadier measure of the work than wall time."""

    iters: int
    seconds: float
    cpu_seconds: float
    loss_first: float
    loss_last: float
    gaussians_per_step: int
    dirs_per_gaussian: int
    psnr_db: float | None = None


def fit(
    mlp_spec: MLPSpec,
    embed: Callable[[torch.Tensor], torch.Tensor],
    groups: list[dict],
    mlp_params: dict[str, torch.Tensor],
    sh: torch.Tensor,  # [N, K, 3]
    weights: torch.Tensor | None,  # [N]
    dir_sampler: DirSampler,
    *,
    iters: int,
    batch: int,
    dirs_per_gaussian: int,
    generator: torch.Generator,
    progress: Progress | None,
) -> TrainStats:
    """Adam on ``groups`` (torch param groups) for ``iters`` steps; ``embed(gidx)`` gives the
    embeddings [G, E] of a batch of Gaussian indices, differentiable in what is trained."""
    t0, c0 = time.perf_counter(), time.process_time()
    n = sh.shape[0]
    d = max(1, dirs_per_gaussian)
    sampler = GaussianSampler(n, max(1, batch // d), generator)
    opt = torch.optim.Adam(groups, betas=(0.9, 0.99), eps=1e-15, fused=True)
    gamma = LR_FINAL ** (1.0 / max(1, iters - 1))
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma)
    if weights is not None:
        weights = weights / weights.mean().clamp_min(1e-12)
    first = last = math.nan
    for step in range(iters):
        gidx = sampler.next()
        dirs = dir_sampler.sample(gidx, d, generator)
        dsh = mlpmod.sh_basis_torch(dirs)
        target = targets(mlp_spec, sh[gidx], dsh)
        pred = mlpmod.forward(mlp_spec, mlp_params, embed(gidx), dsh)
        err = (pred - target).square()
        if weights is not None:
            err = err * weights[gidx].repeat_interleave(d)[:, None]
        loss = err.mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        last = float(loss.detach())
        if step == 0:
            first = last
        if progress is not None:
            progress(step + 1, iters)
    return TrainStats(
        iters=iters,
        seconds=time.perf_counter() - t0,
        cpu_seconds=time.process_time() - c0,
        loss_first=first,
        loss_last=last,
        gaussians_per_step=sampler.g,
        dirs_per_gaussian=d,
    )
