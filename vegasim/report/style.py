"""One look for every figure: colours per policy, processor, task and object state.

A reader who learns in the first plot that ``vega`` is blue and the GPU orange should find
them so in every other plot, in the report and in ``vegasim viz``. Colours come from
colour-blind-safe palettes (Okabe-Ito for policies, Paul Tol's "bright" for tasks); a policy
that is not listed here gets a stable colour from its name (never from its position in the
grid, so adding a policy does not repaint the others).
"""

from __future__ import annotations

import hashlib
from typing import Any

POLICY_COLOURS: dict[str, str] = {
    "vega": "#0072B2",  # blue
    "random": "#E69F00",  # orange
    "all": "#009E73",  # bluish green
    "optimal": "#CC79A7",  # reddish purple
    "dyn-only": "#56B4E9",  # sky blue
    "prox-only": "#D55E00",  # vermillion
    "critical": "#6A3D9A",  # purple
    "oracle": "#000000",  # black: the reference the others are measured against
}
_SPARE = ("#8C564B", "#7F7F7F", "#BCBD22", "#17BECF", "#393B79", "#637939", "#8C6D31", "#843C39")

PROCESSOR_COLOURS: dict[str, str] = {"cpu": "#1B9E77", "gpu": "#D95F02", "npu": "#7570B3"}

TASK_COLOURS: dict[str, str] = {
    "hash": "#4477AA",
    "mlp": "#EE6677",
    "sort": "#228833",
    "raster": "#CCBB44",
    "reconstruct": "#66CCEE",
    "cull": "#AA3377",
    "gov_switch": "#555555",
}

# Object states of objects.csv; computed states share the processor's colour.
STATE_ORDER: tuple[str, ...] = ("cpu", "gpu", "reuse", "undrawn", "culled")
STATE_LABELS: dict[str, str] = {
    "cpu": "computed on CPU",
    "gpu": "computed on GPU",
    "reuse": "reused (last results)",
    "undrawn": "visible, not drawn (no results yet)",
    "culled": "culled (outside the view)",
}
STATE_COLOURS: dict[str, str] = {
    "cpu": PROCESSOR_COLOURS["cpu"],
    "gpu": PROCESSOR_COLOURS["gpu"],
    "reuse": "#BDBDBD",
    "undrawn": "#B2182B",
    "culled": "#FFFFFF",
}

DEVICE_HATCHES: tuple[str, ...] = ("", "//", "..", "xx", "\\\\", "++")
DEVICE_LINESTYLES: tuple[str, ...] = ("-", "--", ":", "-.")


def policy_colour(name: str) -> str:
    """The colour of policy ``name`` (stable for names not listed, from a hash of the name)."""
    c = POLICY_COLOURS.get(name)
    if c is not None:
        return c
    h = int(hashlib.sha256(name.encode()).hexdigest()[:8], 16)
    return _SPARE[h % len(_SPARE)]


def task_colour(name: str) -> str:
    return TASK_COLOURS.get(name, "#999999")


def processor_colour(name: str) -> str:
    return PROCESSOR_COLOURS.get(name.split(".")[0], "#999999")


def setup_matplotlib() -> Any:
    """matplotlib on the Agg backend with the report's defaults; returns ``pyplot``."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {
            "figure.dpi": 100,
            "savefig.dpi": 110,
            "font.size": 9.5,
            "axes.titlesize": 10.5,
            "axes.labelsize": 9.5,
            "legend.fontsize": 8.5,
            "legend.framealpha": 0.9,
            "axes.grid": True,
            "grid.alpha": 0.3,
            "axes.spines.top": False,
            "axes.spines.right": False,
            "figure.constrained_layout.use": True,
        }
    )
    return plt
