"""What every renderer backend shares: the output record, camera constants, SH constants and
input checking.

The semantics are those of the original 3DGS rasterizer (graphdeco-inria
diff-gaussian-rasterization, ``forward.cu``); docs/architecture.md, "Renderer semantics", lists them. The constants
below are the rasterizer's own.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..camera import Camera
from ..gaussians import Gaussians

# The numba kernels freeze these constants when they compile, and numba's on-disk cache is
# keyed on the kernel's own file: after changing one, touch _fast_kernels.py,
# _blend_kernels.py and _twin_kernels.py (or clear the cache, see vegasim._jit).
TILE = 16  # BLOCK_X = BLOCK_Y in the CUDA rasterizer
# in_frustum drops view depth <= 0.2f; the float32 constant, so that a Gaussian at exactly
# z = 0.2f is dropped here too.
NEAR_Z = float(np.float32(0.2))
FOV_CLAMP = 1.3  # computeCov2D clamps x/z and y/z to +-1.3 tan(fov/2)
COV2D_BLUR = 0.3  # added to the 2D covariance's diagonal (low-pass filter)
LAMBDA_FLOOR = 0.1  # max(0.1, mid^2 - det) in the eigenvalue for the radius
ALPHA_MAX = 0.99
ALPHA_MIN = 1.0 / 255.0
T_STOP = 1e-4  # a pixel stops when T * (1 - alpha) < T_STOP
# No Gaussian is drawn wider than this 2D standard deviation, in pixels: each linear scale is
# clamped, per view, to ``SCALE_PX_MAX * z / scale_norm(camera)`` (z the Gaussian's view depth;
# see :func:`scale_cap`). vegasim's own addition, not the CUDA rasterizer's: there a huge
# scale overflows float32. Below the cap every backend computes the covariance, its
# determinant and the tile rectangle to float64 rounding (the determinant's relative error
# is ~eps * SCALE_PX_MAX^2 / COV2D_BLUR, 7e-6); far above it that cancellation leaves noise
# (a negative determinant, a conic with the wrong sign) and the tile rectangle overflows
# every integer. A splat with a 1e5 px standard deviation is flat over any image (its alpha
# varies by under 0.2% across a 4K frame), so the cap only touches splats that already are.
SCALE_PX_MAX = 1e5

# Real spherical harmonics constants (sh_utils / auxiliary.h).
SH_C0 = 0.28209479177387814
SH_C1 = 0.4886025119029199
SH_C2 = (
    1.0925484305920792,
    -1.0925484305920792,
    0.31539156525252005,
    -1.0925484305920792,
    0.5462742152960396,
)
SH_C3 = (
    -0.5900435899266435,
    2.890611442640554,
    -0.4570457994644658,
    0.3731763325901154,
    -0.4570457994644658,
    1.445305721320277,
    -0.5900435899266435,
)

BACKENDS = ("fast", "torch", "oracle")


@dataclass(frozen=True, eq=False)
class RenderOutput:
    """One rendered view.

    ``image`` is linear float32 [H, W, 3] as blended (``C + T·background``), before any
    clipping or quantisation. ``depth`` is the accumulated ``Σ z_i·α_i·T_i`` (the view depth
    weighted by blend weight, as the depth-output forks of the 3DGS rasterizer give it;
    divide by ``alpha`` for the expected depth of the covered part). ``alpha`` is ``1 - T``.
    ``object_map`` is the object id of the Gaussian with the largest blend weight ``α·T`` at
    each pixel (the front-most one on ties), -1 where nothing was blended.

    ``stats``: ``n_drawn`` (Gaussians with a non-empty tile rectangle), ``tile_pairs`` (sum
    of their rectangles' tile counts, the CUDA rasterizer's number of sort keys), ``blends``
    (pixel-splat blends made, early stop included) and ``timings_ms`` with ``preprocess``,
    ``binning`` and ``blend``.
    """

    image: np.ndarray  # [H, W, 3] float32
    depth: np.ndarray | None = None  # [H, W] float32
    alpha: np.ndarray | None = None  # [H, W] float32
    object_map: np.ndarray | None = None  # [H, W] int32
    stats: dict = field(default_factory=dict)


@dataclass(frozen=True)
class CameraConsts:
    """The numbers of a camera the rasterizer uses, in float64."""

    width: int
    height: int
    fx: float
    fy: float
    tan_fovx: float
    tan_fovy: float
    world_to_view: np.ndarray  # [3, 3] rotation part (camera.rotation transposed)
    translation: np.ndarray  # [3] so that view = world_to_view @ p + translation
    campos: np.ndarray  # [3] camera centre, world

    @property
    def grid(self) -> tuple[int, int]:
        """Tiles across and down."""
        return (self.width + TILE - 1) // TILE, (self.height + TILE - 1) // TILE


def camera_consts(camera: Camera) -> CameraConsts:
    """Extract the rasterizer's camera constants from a :class:`Camera`; raises
    ``ValueError`` naming the field unless the focal lengths are finite and positive."""
    for name in ("fx", "fy"):
        v = float(getattr(camera, name))
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"camera {name} must be a finite positive number of pixels, got {v!r}")
    r = np.ascontiguousarray(camera.rotation.T, dtype=np.float64)
    pos = np.asarray(camera.position, np.float64)
    return CameraConsts(
        width=int(camera.width),
        height=int(camera.height),
        fx=float(camera.fx),
        fy=float(camera.fy),
        tan_fovx=camera.width / (2.0 * camera.fx),
        tan_fovy=camera.height / (2.0 * camera.fy),
        world_to_view=r,
        translation=-r @ pos,
        campos=pos.copy(),
    )


def scale_cap(fx: float, fy: float, tan_fovx: float, tan_fovy: float) -> float:
    """``SCALE_PX_MAX / scale_norm``: times a Gaussian's view depth z, the largest linear scale
    the rasterizer uses (:data:`SCALE_PX_MAX`). ``scale_norm^2 = fx^2 (1 + limx^2) + fy^2 (1 +
    limy^2)`` (``lim = FOV_CLAMP tan(fov/2)``) bounds the squared Frobenius norm of the EWA
    Jacobian times z, the x/z, y/z clamp included, so a capped Gaussian's 2D covariance has no
    eigenvalue above ``SCALE_PX_MAX^2`` (plus the blur). Written with ``fx limx`` (0.65 W)
    so that no focal length, however small or large, makes it NaN (a huge one gives 0). The
    fast path's kernel computes the same expression in the same order: every backend caps at
    the same value."""
    hx = fx * (FOV_CLAMP * tan_fovx)
    hy = fy * (FOV_CLAMP * tan_fovy)
    return SCALE_PX_MAX / math.sqrt(fx * fx + hx * hx + fy * fy + hy * hy)


def parse_background(background: Sequence[float]) -> np.ndarray:
    """The background as float64 [3]; raises ``ValueError`` unless three finite numbers."""
    bg = np.asarray(background, dtype=np.float64).reshape(-1)
    if bg.shape != (3,) or not np.isfinite(bg).all():
        raise ValueError(f"background must be three finite numbers, got {background!r}")
    return bg


def check_colors(colors: np.ndarray | None, n: int) -> np.ndarray | None:
    """Per-Gaussian RGB [N, 3] as contiguous float32, or None."""
    if colors is None:
        return None
    c = np.ascontiguousarray(colors, dtype=np.float32)
    if c.shape != (n, 3):
        raise ValueError(f"colors has shape {c.shape}, expected ({n}, 3)")
    if not np.isfinite(c).all():
        raise ValueError("colors must be finite")
    return c


def check_order(order: np.ndarray | None, n: int) -> np.ndarray | None:
    """A supplied blending order [M] as int64 indices into the Gaussians, or None."""
    if order is None:
        return None
    o = np.asarray(order)
    if o.ndim != 1 or not (o.size == 0 or np.issubdtype(o.dtype, np.integer)):
        raise ValueError("order must be a 1-D integer array of Gaussian indices")
    o = np.ascontiguousarray(o, dtype=np.int64)
    if o.size and (o.min() < 0 or o.max() >= n):
        raise ValueError(f"order holds indices outside 0..{n - 1}")
    return o


def tile_rect(mx: float, my: float, radius: float, grid: tuple[int, int]) -> tuple[int, ...]:
    """getRect of the CUDA rasterizer: tiles ``[x0, x1) x [y0, y1)`` that the square of
    half-side ``radius`` around the 2D mean touches, clamped to the grid. C's ``(int)``
    truncates towards zero, as Python's ``int`` does; both ends are clamped at 0 after it."""
    gx, gy = grid

    def clamp(v: float, hi: int) -> int:
        if not math.isfinite(v):
            return 0 if v < 0 else hi
        return min(hi, max(0, int(v)))

    return (
        clamp((mx - radius) / TILE, gx),
        clamp((my - radius) / TILE, gy),
        clamp((mx + radius + TILE - 1) / TILE, gx),
        clamp((my + radius + TILE - 1) / TILE, gy),
    )


def eval_sh(sh, dirs):
    """RGB from SH coefficients [N, K, 3] along unit directions [N, 3] (computeColorFromSH
    before the +0.5 and the clamp), in the dtype of the inputs. Arithmetic and slicing only,
    so numpy arrays and torch tensors alike (differentiable in both arguments)."""
    k = sh.shape[1]
    x, y, z = dirs[:, 0:1], dirs[:, 1:2], dirs[:, 2:3]
    res = SH_C0 * sh[:, 0]
    if k > 1:
        res = res - SH_C1 * y * sh[:, 1] + SH_C1 * z * sh[:, 2] - SH_C1 * x * sh[:, 3]
    if k > 4:
        xx, yy, zz = x * x, y * y, z * z
        xy, yz, xz = x * y, y * z, x * z
        res = (
            res
            + SH_C2[0] * xy * sh[:, 4]
            + SH_C2[1] * yz * sh[:, 5]
            + SH_C2[2] * (2.0 * zz - xx - yy) * sh[:, 6]
            + SH_C2[3] * xz * sh[:, 7]
            + SH_C2[4] * (xx - yy) * sh[:, 8]
        )
        if k > 9:
            res = (
                res
                + SH_C3[0] * y * (3.0 * xx - yy) * sh[:, 9]
                + SH_C3[1] * xy * z * sh[:, 10]
                + SH_C3[2] * y * (4.0 * zz - xx - yy) * sh[:, 11]
                + SH_C3[3] * z * (2.0 * zz - 3.0 * xx - 3.0 * yy) * sh[:, 12]
                + SH_C3[4] * x * (4.0 * zz - xx - yy) * sh[:, 13]
                + SH_C3[5] * z * (xx - yy) * sh[:, 14]
                + SH_C3[6] * x * (xx - 3.0 * yy) * sh[:, 15]
            )
    return res


def check_inputs(
    gaussians: Gaussians,
    colors: np.ndarray | None,
    order: np.ndarray | None,
    background: Sequence[float],
) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray]:
    """Validate the optional inputs of :func:`vegasim.render.render` in one place."""
    n = gaussians.n
    return check_colors(colors, n), check_order(order, n), parse_background(background)
