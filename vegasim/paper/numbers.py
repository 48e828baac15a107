"""The Vega paper's own numbers, as printed in its tables and text (the reference column of
``vegasim paper``). Nothing here is fitted or used by the simulator: these are only set beside
vegasim's numbers, with the difference.

Datasets: ``flame_steak`` (Neu3D), whose analogue here is the ``kitchen`` preset, and
``basketball`` (Panoptic Sports), whose analogue is ``court``.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

SCENES = MappingProxyType({"kitchen": "flame_steak", "court": "basketball"})
"""vegasim preset -> the paper's video it stands in for."""

# Table 1 ("Quantitative results"): the Vega rows. Compression is printed for Vega (Base) only
# (the S24 and S25 rows play the same stream, printed as "-"); FPS only on the row's phone for
# the S24/S25 rows. LPIPS is the VGG-based one.
TABLE1: Any = MappingProxyType(
    {
        "flame_steak": {
            "Vega (Base)": {
                "compression_pct": 98.9,
                "psnr_db": 30.19,
                "ssim": 0.930,
                "lpips": 0.155,
                "fps_s24": 10.1,
                "fps_s25": 17.3,
            },
            "Vega (S24)": {"psnr_db": 28.11, "ssim": 0.913, "lpips": 0.159, "fps_s24": 31.7},
            "Vega (S25)": {"psnr_db": 29.19, "ssim": 0.923, "lpips": 0.156, "fps_s25": 31.4},
        },
        "basketball": {
            "Vega (Base)": {
                "compression_pct": 98.9,
                "psnr_db": 28.26,
                "ssim": 0.907,
                "lpips": 0.154,
                "fps_s24": 8.5,
                "fps_s25": 16.0,
            },
            "Vega (S24)": {"psnr_db": 26.18, "ssim": 0.877, "lpips": 0.193, "fps_s24": 33.3},
            "Vega (S25)": {"psnr_db": 26.64, "ssim": 0.881, "lpips": 0.185, "fps_s25": 32.3},
        },
    }
)

# Table 2 ("PSNR for various processor configurations"), dB; Vega kept over 30 FPS in all.
TABLE2: Any = MappingProxyType(
    {
        "flame_steak": {
            ("galaxy-s24", "cpu"): 26.98,
            ("galaxy-s24", "cpu+gpu"): 29.30,
            ("galaxy-s24", "cpu+gpu+npu"): 29.66,
            ("galaxy-s25", "cpu"): 27.04,
            ("galaxy-s25", "cpu+gpu"): 29.41,
            ("galaxy-s25", "cpu+gpu+npu"): 30.16,
        },
        "basketball": {
            ("galaxy-s24", "cpu"): 18.71,
            ("galaxy-s24", "cpu+gpu"): 26.34,
            ("galaxy-s24", "cpu+gpu+npu"): 26.69,
            ("galaxy-s25", "cpu"): 18.81,
            ("galaxy-s25", "cpu+gpu"): 26.35,
            ("galaxy-s25", "cpu+gpu+npu"): 26.97,
        },
    }
)

# Fig. 11 (encoder ablation), as §8.2's text gives it: the change of data size per frame
# against the previous rung (percent), PSNR against Base (dB), and Vega's compression rate.
# The figure's absolute sizes and PSNRs are plotted only, not printed.
FIG11: Any = MappingProxyType(
    {
        "flame_steak": {
            "big": {"size_change_pct": -39.87, "psnr_vs_base_db": 1.24},
            "tiny": {"size_change_pct": -71.45, "psnr_vs_base_db": 0.49},
            "vega": {"size_change_pct": -88.86, "psnr_vs_base_db": 1.00, "compression_pct": 98.1},
        },
        "basketball": {
            "big": {"size_change_pct": -26.03, "psnr_vs_base_db": 2.70},
            "tiny": {"size_change_pct": -72.7, "psnr_vs_base_db": 2.34},
            "vega": {"size_change_pct": -80.18, "psnr_vs_base_db": 2.55, "compression_pct": 96.0},
        },
    }
)

# Fig. 12 (random vs priority selection at 30 FPS), as §8.2's text gives it: Vega's PSNR
# minus Random's, dB.
FIG12: Any = MappingProxyType(
    {
        "flame_steak": {"galaxy-s24": 0.58, "galaxy-s25": 1.04},
        "basketball": {"galaxy-s24": 1.23, "galaxy-s25": 0.75},
    }
)

# Fig. 17 (latency of each task for one object of 5K and 20K Gaussians; MLP on the NPU, the
# others on the GPU): §8.3 gives no number, only the order, hash > MLP > sort > render (rank
# 1 is the slowest), and that each task's latency is proportional to the Gaussians (so 20K
# takes 4x 5K's time).
FIG17_RANK: Any = MappingProxyType({"hash": 1, "mlp": 2, "sort": 3, "raster": 4})
FIG17_RATIO_20K_5K = 4.0
FIG17_SIZES = (5_000, 20_000)
FIG17_PROCESSORS: Any = MappingProxyType(
    {"hash": "gpu", "mlp": "npu", "sort": "gpu", "raster": "gpu"}
)
