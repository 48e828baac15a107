"""Image quality metrics: PSNR, SSIM, CIEDE2000 ΔE and (optionally) FLIP.

Every metric first clips both images to [0, 1]: the renderer's float output can leave that
range and a display cannot. Images are [H, W, 3] RGB, read as
sRGB-encoded values, which is what a 3DGS rasterizer's output is trained to be.

Choices, stated once:

- **PSNR** uses peak 1 and the mean squared error over all pixels and channels. Identical
  images would give infinity; :data:`PSNR_CAP_DB` (100 dB) is returned instead, and every
  value is capped there so that means over frames stay finite.
- **SSIM** is scikit-image's ``structural_similarity`` with ``channel_axis=-1``,
  ``data_range=1``, ``gaussian_weights=True``, ``sigma=1.5``, ``use_sample_covariance=False``
  (an 11x11 Gaussian window, the Wang et al. 2004 reference the usual 3DGS evaluation
  copies). One difference from the 3DGS training code's ``ssim``: scikit-image averages over
  the valid interior (5 px cropped on every side), where 3DGS zero-pads the borders.
- **ΔE (CIEDE2000)**: mean over pixels. ``delta_e2000`` is the oracle through colour-science
  (sRGB decoding, sRGB → XYZ with the sRGB matrix, XYZ → CIE Lab with the D65 white);
  ``delta_e2000_fast`` is the same chain in float32 numpy, tested against it.
- **Fused** (:func:`score`): all three in one parallel numba pass over rows against a
  :class:`Reference`, the ground truth's own terms computed once (its SSIM local means and
  variances, its Lab), since every image of a frame is compared with the same truth. The
  same definitions: SSIM equal to scikit-image's and ΔE (float64) to colour-science's to
  rounding, PSNR to numpy's; the same bits for any thread count and numba target
  (:mod:`vegasim.render._metric_kernels`). This is what the player uses.
- **FLIP** (``flip``) uses NVIDIA's ``flip-evaluator`` package in LDR mode when it is
  installed (``pip install vegasim[flip]``); it is never required.
- **LPIPS** is not offered: it needs network weights that cannot be fetched here.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

PSNR_CAP_DB = 100.0

# colour-science's sRGB colourspace (IEC 61966-2-1 matrix, rounded to 4 digits) and the
# CIE 1931 2° D65 white point xy = (0.3127, 0.3290).
_SRGB_TO_XYZ = np.array(
    [[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]
)
_D65_XY = (0.3127, 0.3290)
_D65_XYZ = np.array([_D65_XY[0] / _D65_XY[1], 1.0, (1.0 - _D65_XY[0] - _D65_XY[1]) / _D65_XY[1]])


def _pair(img: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both images as float arrays clipped to [0, 1]; shapes must match and be [H, W, 3]."""
    a = np.asarray(img)
    b = np.asarray(ref)
    if a.shape != b.shape:
        raise ValueError(f"image shapes differ: {a.shape} vs {b.shape}")
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"expected [H, W, 3] images, got {a.shape}")
    return np.clip(a, 0.0, 1.0), np.clip(b, 0.0, 1.0)


def mse(img: np.ndarray, ref: np.ndarray) -> float:
    """Mean squared error over pixels and channels, after clipping to [0, 1]."""
    a, b = _pair(img, ref)
    d = a.astype(np.float64) - b.astype(np.float64)
    return float(np.mean(d * d))


def psnr(img: np.ndarray, ref: np.ndarray) -> float:
    """PSNR in dB with peak 1, capped at :data:`PSNR_CAP_DB` (identical images)."""
    e = mse(img, ref)
    if e <= 10.0 ** (-PSNR_CAP_DB / 10.0):
        return PSNR_CAP_DB
    return float(-10.0 * math.log10(e))


def ssim(img: np.ndarray, ref: np.ndarray) -> float:
    """Mean SSIM (scikit-image, Gaussian 11x11 window σ = 1.5, see the module docstring)."""
    from skimage.metrics import structural_similarity

    a, b = _pair(img, ref)
    return float(
        structural_similarity(
            a.astype(np.float64),
            b.astype(np.float64),
            channel_axis=-1,
            data_range=1.0,
            gaussian_weights=True,
            sigma=1.5,
            use_sample_covariance=False,
        )
    )


def _lab_colour_science(rgb: np.ndarray) -> np.ndarray:  # [..., 3]
    import colour

    xyz = colour.sRGB_to_XYZ(rgb, apply_cctf_decoding=True)
    return colour.XYZ_to_Lab(xyz, illuminant=np.array(_D65_XY))


def delta_e2000_map(img: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per-pixel CIEDE2000 ΔE [H, W] via colour-science (float64, the oracle)."""
    import colour

    a, b = _pair(img, ref)
    return colour.delta_E(
        _lab_colour_science(a.astype(np.float64)),
        _lab_colour_science(b.astype(np.float64)),
        method="CIE 2000",
    )


def delta_e2000(img: np.ndarray, ref: np.ndarray) -> float:
    """Mean CIEDE2000 ΔE via colour-science (sRGB → XYZ → Lab, D65)."""
    return float(np.mean(delta_e2000_map(img, ref)))


# -- fast float32 CIEDE2000 ---------------------------------------------------------------
def _pick(mask: np.ndarray, yes: np.ndarray, no: np.ndarray) -> np.ndarray:
    """``np.where(mask, yes, no)`` for finite float32 arrays, exactly, by multiplying with
    0/1: several times faster than ``np.where``, which numpy does not vectorise."""
    m = mask.astype(np.float32)
    return yes * m + no * (np.float32(1.0) - m)


def _lab_planes(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # [..., 3]
    """sRGB-encoded RGB -> CIE Lab (D65) as three contiguous float32 planes (strided
    channel views would keep numpy from vectorising every later operation)."""
    f = np.float32
    planes = np.ascontiguousarray(np.moveaxis(np.asarray(rgb, f), -1, 0))
    lin = _pick(planes <= f(0.04045), planes / f(12.92), ((planes + f(0.055)) / f(1.055)) ** f(2.4))
    m = (_SRGB_TO_XYZ / _D65_XYZ[:, None]).astype(f)  # XYZ / white folded in
    eps = f((24.0 / 116.0) ** 3)
    # g = f(t) - 16/116, so that a and b are differences of g: near black (the linear
    # branch) they then keep full float32 precision instead of cancelling against 16/116,
    # and the hue of a nearly black pixel stays what colour-science computes.
    gx, gy, gz = (
        _pick(t > eps, np.cbrt(t) - f(16.0 / 116.0), t * f(841.0 / 108.0))
        for t in (m[i, 0] * lin[0] + m[i, 1] * lin[1] + m[i, 2] * lin[2] for i in range(3))
    )
    return f(116.0) * gy, f(500.0) * (gx - gy), f(200.0) * (gy - gz)


def srgb_to_lab(rgb: np.ndarray) -> np.ndarray:  # [..., 3] in [0, 1]
    """sRGB-encoded RGB -> CIE Lab (D65), float32, the same chain as colour-science."""
    return np.stack(_lab_planes(rgb), axis=-1)


def _pow7(x: np.ndarray) -> np.ndarray:
    x2 = x * x
    return x2 * x2 * x2 * x


def _hue_deg(b: np.ndarray, ap: np.ndarray) -> np.ndarray:
    """Hue angle in [0, 360) degrees, 0 for the achromatic a' = b = 0 (colour-science)."""
    h = np.arctan2(b, ap) * np.float32(180.0 / math.pi)
    h = h + np.float32(360.0) * (h < 0)
    return h * ~((b == 0) & (ap == 0))


def _ciede2000(lab1, lab2) -> np.ndarray:  # (L, a, b) planes or [..., 3] arrays, float32
    """CIEDE2000 on Lab, written as colour-science's intermediate_attributes_CIE2000 (same
    branch rules for hue differences and achromatic colours), in float32."""
    f = np.float32
    if isinstance(lab1, np.ndarray):
        lab1 = tuple(np.ascontiguousarray(lab1[..., i], f) for i in range(3))
        lab2 = tuple(np.ascontiguousarray(lab2[..., i], f) for i in range(3))
    l1, a1, b1 = lab1
    l2, a2, b2 = lab2
    c_bar = (np.sqrt(a1 * a1 + b1 * b1) + np.sqrt(a2 * a2 + b2 * b2)) * f(0.5)
    c7 = _pow7(c_bar)
    g = f(0.5) * (f(1.0) - np.sqrt(c7 / (c7 + f(25.0**7))))
    ap1 = (f(1.0) + g) * a1
    ap2 = (f(1.0) + g) * a2
    cp1 = np.sqrt(ap1 * ap1 + b1 * b1)
    cp2 = np.sqrt(ap2 * ap2 + b2 * b2)
    hp1 = _hue_deg(b1, ap1)
    hp2 = _hue_deg(b2, ap2)
    dl = l2 - l1
    dc = cp2 - cp1
    dh = hp2 - hp1
    cprod = cp1 * cp2
    chromatic = cprod != 0
    dh = (dh - f(360.0) * (dh > 180) + f(360.0) * (dh < -180)) * chromatic
    rad = f(math.pi / 180.0)
    d_big_h = f(2.0) * np.sqrt(cprod) * np.sin(dh * (rad * f(0.5)))
    l_bar = (l1 + l2) * f(0.5)
    cp_bar = (cp1 + cp2) * f(0.5)
    hsum = hp1 + hp2
    far = np.abs(hp1 - hp2) > 180
    shift = f(360.0) * (far & (hsum < 360)) - f(360.0) * (far & (hsum >= 360))
    h_bar = _pick(chromatic, (hsum + shift) * f(0.5), hsum)
    hr = h_bar * rad
    t = (
        f(1.0)
        - f(0.17) * np.cos(hr - f(30.0) * rad)
        + f(0.24) * np.cos(f(2.0) * hr)
        + f(0.32) * np.cos(f(3.0) * hr + f(6.0) * rad)
        - f(0.20) * np.cos(f(4.0) * hr - f(63.0) * rad)
    )
    q = (h_bar - f(275.0)) / f(25.0)
    d_theta = f(30.0) * np.exp(-(q * q))
    cb7 = _pow7(cp_bar)
    r_c = f(2.0) * np.sqrt(cb7 / (cb7 + f(25.0**7)))
    l50 = (l_bar - f(50.0)) ** 2
    s_l = f(1.0) + f(0.015) * l50 / np.sqrt(f(20.0) + l50)
    s_c = f(1.0) + f(0.045) * cp_bar
    s_h = f(1.0) + f(0.015) * cp_bar * t
    r_t = -np.sin(f(2.0) * d_theta * rad) * r_c
    ql, qc, qh = dl / s_l, dc / s_c, d_big_h / s_h
    return np.sqrt(np.maximum(ql * ql + qc * qc + qh * qh + r_t * qc * qh, f(0.0)))


def delta_e2000_fast_map(img: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per-pixel CIEDE2000 ΔE [H, W] in float32 numpy."""
    a, b = _pair(img, ref)
    return _ciede2000(_lab_planes(a), _lab_planes(b))


def delta_e2000_fast(img: np.ndarray, ref: np.ndarray) -> float:
    """Mean CIEDE2000 ΔE, float32 numpy (agrees with :func:`delta_e2000` to < 1e-3)."""
    return float(np.mean(delta_e2000_fast_map(img, ref), dtype=np.float64))


# -- fused: all three in one pass against a precomputed reference -----------------------
SSIM_SIGMA = 1.5
SSIM_TRUNCATE = 3.5  # scikit-image's for gaussian_weights=True
SSIM_K1, SSIM_K2 = 0.01, 0.03


def _ssim_weights(sigma: float = SSIM_SIGMA, truncate: float = SSIM_TRUNCATE) -> np.ndarray:
    """SciPy's 1-D Gaussian kernel for ``gaussian_filter(sigma, truncate)``, computed as it
    does (radius ``int(truncate * sigma + 0.5)``, normalised by its sum)."""
    radius = int(truncate * sigma + 0.5)
    x = np.arange(-radius, radius + 1)
    phi = np.exp(-0.5 / (sigma * sigma) * x**2)
    return phi / phi.sum()


_SSIM_W = _ssim_weights()
_R = (_SSIM_W.size - 1) // 2  # 5: the kernels' 11 taps are written out for this window


class Reference:
    """A ground-truth image's own terms of every fused metric, computed once and shared by
    every image scored against it (each policy's, the all-computed one): the image clipped
    to [0, 1] in float64, its SSIM local means and variances per channel (Gaussian window,
    over the interior that the SSIM mean is taken on) and its CIE Lab and chroma per pixel.

    About 8x the float32 image's bytes: 18 MB at 640x360, 108 MB at 1352x1014. ``reuse``:
    a Reference of the same size whose arrays are overwritten instead of allocating new ones
    (fresh arrays of that size cost page faults: a third of the time at 1352x1014); it
    then holds this image's terms.
    """

    __slots__ = ("image", "mean", "var", "lab", "shape", "_flat")
    image: np.ndarray
    mean: np.ndarray
    var: np.ndarray
    lab: np.ndarray

    def __init__(self, ref: np.ndarray, *, reuse: Reference | None = None) -> None:
        from . import _metric_kernels as K

        b = np.asarray(ref)
        if b.ndim != 3 or b.shape[2] != 3:
            raise ValueError(f"expected an [H, W, 3] image, got {b.shape}")
        h, wd = b.shape[:2]
        r = _R
        if min(h, wd) < 2 * r + 1:
            raise ValueError(
                f"SSIM's {2 * r + 1}x{2 * r + 1} window exceeds the image extent {h}x{wd}"
            )
        self.shape = b.shape
        if reuse is not None and reuse.shape == b.shape:
            self.image, self.mean, self.var, self.lab = (
                reuse.image,
                reuse.mean,
                reuse.var,
                reuse.lab,
            )
            np.clip(b, 0.0, 1.0, out=self.image)
        else:
            self.image = np.clip(b, 0.0, 1.0).astype(np.float64)
            self.mean = np.empty((h - 2 * r, (wd - 2 * r) * 3))
            self.var = np.empty_like(self.mean)
            self.lab = np.empty((h, 4, wd))
        self._flat = self.image.reshape(h, wd * 3)
        K.reference_terms(self._flat, _SSIM_W, self.mean, self.var, self.lab)


class Scores(NamedTuple):
    """What :func:`score` returns; the maps are None unless asked for."""

    psnr_db: float
    ssim: float
    delta_e: float
    error_map: np.ndarray | None = None  # [H, W] squared error, mean over channels
    delta_e_map: np.ndarray | None = None  # [H, W] CIEDE2000 ΔE


def reference(ref: np.ndarray, *, reuse: Reference | None = None) -> Reference:
    """The precomputed terms of ``ref`` (see :class:`Reference`; ``reuse``'s arrays are
    overwritten where it has ref's size)."""
    return Reference(ref, reuse=reuse)


def _float_image(img: np.ndarray) -> np.ndarray:
    a = np.asarray(img)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"expected an [H, W, 3] image, got {a.shape}")
    if a.dtype not in (np.float32, np.float64):
        a = a.astype(np.float64)
    return np.ascontiguousarray(a)


def image_lab(img: np.ndarray) -> np.ndarray:
    """The CIE Lab planes [H, 3, W] float64 of ``img`` [H, W, 3] (clipped to [0, 1]): its own
    term of ΔE, for a caller that scores one image against several references (the display
    holds a frame for several refreshes, each with its own truth) to compute once and pass
    to :func:`score`."""
    from . import _metric_kernels as K

    a = _float_image(img)
    h, wd = a.shape[:2]
    lab = np.empty((h, 3, wd))
    K.image_lab(a.reshape(h, wd * 3), lab)
    return lab


def score(
    img: np.ndarray,
    ref: Reference | np.ndarray,
    *,
    maps: bool = False,
    lab: np.ndarray | None = None,
) -> Scores:
    """PSNR, SSIM and mean CIEDE2000 ΔE of ``img`` against ``ref`` in one parallel pass.

    The same values as :func:`psnr`, :func:`ssim` (to rounding: the sums run in another
    order, a relative 1e-15) and :func:`delta_e2000` (float64, colour-science's formulas; see
    :mod:`vegasim.render._metric_kernels`), independent of the number of threads.
    ``maps=True`` also returns the per-pixel squared error and ΔE. ``lab``: ``img``'s
    :func:`image_lab`, when the caller has it (computed here otherwise; the same numbers).
    """
    from . import _metric_kernels as K

    if not isinstance(ref, Reference):
        ref = Reference(ref)
    a = _float_image(img)
    if a.shape != ref.shape:
        raise ValueError(f"image shapes differ: {a.shape} vs {ref.shape}")
    h, wd = a.shape[:2]
    if lab is None:
        lab = image_lab(a)
    elif lab.shape != (h, 3, wd) or lab.dtype != np.float64:
        raise ValueError(f"lab must be the image's image_lab(): [{h}, 3, {wd}] float64")
    r = _R
    sse, de = np.empty(h), np.empty(h)
    ss = np.empty((h - 2 * r, 3))
    err_map = np.empty((h, wd) if maps else (0, 0))
    de_map = np.empty((h, wd) if maps else (0, 0))
    K.score_rows(
        a.reshape(h, wd * 3),
        ref._flat,
        ref.mean,
        ref.var,
        ref.lab,
        np.ascontiguousarray(lab),
        _SSIM_W,
        (SSIM_K1 * 1.0) ** 2,
        (SSIM_K2 * 1.0) ** 2,
        sse,
        de,
        ss,
        err_map,
        de_map,
    )
    e = math.fsum(sse) / (h * wd * 3)
    p = PSNR_CAP_DB if e <= 10.0 ** (-PSNR_CAP_DB / 10.0) else -10.0 * math.log10(e)
    n_in = (h - 2 * r) * (wd - 2 * r)
    s = sum(math.fsum(ss[:, c]) / n_in for c in range(3)) / 3.0
    return Scores(
        float(p),
        float(s),
        math.fsum(de) / (h * wd),
        err_map if maps else None,
        de_map if maps else None,
    )


# -- FLIP (optional) ----------------------------------------------------------------------
def flip_available() -> bool:
    """Whether NVIDIA's ``flip-evaluator`` package is importable."""
    try:
        import flip_evaluator  # noqa: F401
    except ImportError:
        return False
    return True


def flip(img: np.ndarray, ref: np.ndarray, *, ppd: float = 67.0) -> float:
    """Mean LDR-FLIP error (0 = identical) at ``ppd`` pixels per degree (FLIP's default 67).

    :raises ImportError: when ``flip-evaluator`` is not installed (``pip install vegasim[flip]``).
    """
    try:
        import flip_evaluator
    except ImportError as e:
        raise ImportError("FLIP needs the flip-evaluator package: pip install vegasim[flip]") from e
    a, b = _pair(img, ref)
    _, mean_err, _ = flip_evaluator.evaluate(
        np.ascontiguousarray(b, np.float32),
        np.ascontiguousarray(a, np.float32),
        "LDR",
        applyMagma=False,
        parameters={"ppd": float(ppd)},
    )
    return float(mean_err)
