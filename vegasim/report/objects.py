"""Why a policy chose what it chose: per object, how often it was computed, against Eq. 8's terms.

A policy ranks the visible objects of every frame by ``prio = dyn + prox + δ·age`` (or its own
rule) and computes what fits its budgets. :func:`object_choices` reduces each run's
objects.csv (one row per shown frame and object) to one row per object: the share of shown
frames it was computed (on each processor), reused, visible but not drawn yet, or culled,
and the means of ``dyn``, ``prox``, ``age`` and ``prio`` over the frames it was visible (what
the policy saw when it decided). Shares are per replicate, then averaged over the replicates
of a (policy, device, configuration) cell, the computed share with its 95% interval (clipped
to [0, 1]: :data:`~.stats.SHARE`).

The report draws one :func:`fig_object_choices` per policy and writes the table as
``object_choices.csv`` beside report.md (:data:`CSV_NAME`, columns :data:`COLUMNS`), so that a
script reads the same numbers the figure shows.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from .runs import Group, cell_label, cells_of, policies_of
from .stats import SHARE, estimate_in
from .style import (
    DEVICE_HATCHES,
    STATE_COLOURS,
    STATE_LABELS,
    policy_colour,
    processor_colour,
    setup_matplotlib,
)

CSV_NAME = "object_choices.csv"
NOT_COMPUTED = ("reuse", "undrawn", "culled")
"""objects.csv states that are not a computation; any other state names the processor."""
MAX_OBJECTS = 60
"""Objects drawn per figure at most: the most often visible ones (the table keeps them all)."""

COLUMNS: tuple[str, ...] = (
    "policy",
    "device",
    "config",
    "object",
    "name",
    "replicates",
    "shown_frames",
    "visible_share",
    "computed_share",
    "computed_share_lo",
    "computed_share_hi",
    "computed_of_visible",
    "cpu_share",
    "gpu_share",
    "reuse_share",
    "undrawn_share",
    "culled_share",
    "dyn_mean",
    "prox_mean",
    "age_mean",
    "prio_mean",
    "mse_mean",
)
"""object_choices.csv's columns (a processor other than cpu and gpu adds its ``<name>_share``
after ``gpu_share``). Shares are of shown frames except ``computed_of_visible`` (of the frames
the object was visible); the ``*_mean`` columns are means over the frames it was visible
(``mse_mean``: over the rendered frames that scored it); ``computed_share_lo``/``_hi`` are the
95% interval over replicates (empty with one)."""


def _per_run(objects: Any) -> Any:
    """One run's objects.csv reduced to one row per object (shares of its shown frames)."""
    import pandas as pd

    o = objects
    computed = ~o["state"].isin(NOT_COMPUTED)
    vis = o["visible"].astype(bool)
    n = o.groupby("object").size()
    out = pd.DataFrame({"shown_frames": n})
    out["visible_share"] = vis.groupby(o["object"]).sum() / n
    out["computed_share"] = computed.groupby(o["object"]).sum() / n
    counts = o.groupby(["object", "state"]).size().unstack(fill_value=0)
    for state in counts.columns:
        out[f"{state}_share"] = counts[state] / n
    seen = o[vis]
    for col in ("dyn", "prox", "age", "prio"):
        out[f"{col}_mean"] = seen.groupby("object")[col].mean() if col in seen else np.nan
    out["computed_of_visible"] = (computed & vis).groupby(o["object"]).sum() / vis.groupby(
        o["object"]
    ).sum()
    out["mse_mean"] = o.groupby("object")["mse"].mean() if "mse" in o else np.nan
    return out


def object_choices(groups: Sequence[Group]) -> Any:
    """The per-object table (see the module docstring): one row per policy, device,
    configuration and object, in the grid's order and by object id."""
    import pandas as pd

    procs = ["cpu", "gpu"]
    rows = []
    for g in groups:
        per = [_per_run(r.objects) for r in g.runs if len(r.objects)]
        if not per:
            continue
        for p in per:
            procs += [
                c[:-6]
                for c in p.columns
                if c.endswith("_share")
                and c[:-6] not in procs
                and c[:-6] not in NOT_COMPUTED
                and c[:-6] not in ("visible", "computed")
            ]
        names = g.runs[0].object_names()
        ids = sorted(set().union(*(p.index for p in per)))
        for k in ids:
            reps = [p.loc[k] for p in per if k in p.index]
            row: dict[str, Any] = {
                "policy": g.policy,
                "device": g.device,
                "config": g.config,
                "object": int(k),
                "name": names.get(int(k), ""),
                "replicates": len(reps),
            }
            for col in reps[0].index:
                vals = [float(r.get(col, 0.0 if col.endswith("_share") else np.nan)) for r in reps]
                finite = [v for v in vals if np.isfinite(v)]
                row[col] = float(np.mean(finite)) if finite else np.nan
            ci = estimate_in([float(r["computed_share"]) for r in reps], SHARE)
            row["computed_share_lo"], row["computed_share_hi"] = ci.lo, ci.hi
            rows.append(row)
    cols = list(COLUMNS)
    extra = [f"{p}_share" for p in dict.fromkeys(procs) if p not in ("cpu", "gpu")]
    cols[cols.index("gpu_share") + 1 : cols.index("gpu_share") + 1] = extra
    df = pd.DataFrame(rows)
    for c in cols:
        if c not in df:
            df[c] = 0.0 if c.endswith("_share") and not c.startswith("computed_share_") else np.nan
    share = [c for c in cols if c.endswith("_share")]
    df[share] = df[share].fillna(0.0)
    return df[cols].reset_index(drop=True) if len(df) else pd.DataFrame(columns=cols)


def write_csv(table: Any, path: Path) -> Path:
    """The table as CSV (6 significant digits; an empty cell where there is no value)."""
    table.to_csv(path, index=False, float_format="%.6g")
    return path


def _states(table: Any) -> list[str]:
    """Stacked states, computed ones first (each processor in its colour), then the rest."""
    procs = [
        c[:-6]
        for c in table.columns
        if c.endswith("_share") and c[:-6] not in NOT_COMPUTED + ("visible", "computed")
    ]
    return procs + list(NOT_COMPUTED)


def _state_colour(state: str) -> str:
    return STATE_COLOURS.get(state) or processor_colour(state)


def fig_object_choices(
    groups: Sequence[Group], policy: str, table: Any | None = None
) -> Any | None:
    """What ``policy`` did with each object, against the terms it ranked them by: left, the
    share of shown frames each object was computed (per processor), reused, not drawn yet or
    culled (one bar per device and configuration, with the computed share's interval over
    replicates); right, its mean dyn, prox and age over the frames it was visible. None when
    the policy has no object rows."""
    from matplotlib.patches import Patch

    table = object_choices(groups) if table is None else table
    t = table[table["policy"] == policy]
    if not len(t):
        return None
    all_cells = cells_of(groups)
    cells = [c for c in all_cells if ((t["device"] == c[0]) & (t["config"] == c[1])).any()]
    ids = sorted(t["object"].unique())
    total = len(ids)
    if total > MAX_OBJECTS:
        vis = t.groupby("object")["visible_share"].max().sort_values(ascending=False, kind="stable")
        ids = sorted(vis.index[:MAX_OBJECTS])
    names = dict(zip(t["object"], t["name"]))
    states = _states(table)
    nc = len(cells)
    row_h = 0.21 + 0.11 * (nc - 1)
    plt = setup_matplotlib()
    fig, axes = plt.subplots(
        1,
        4,
        figsize=(11.0, 1.5 + row_h * len(ids)),
        sharey=True,
        gridspec_kw={"width_ratios": [3.2, 1.1, 1.1, 1.1]},
    )
    y = {k: i for i, k in enumerate(ids)}
    bar_h = 0.8 / nc
    reps = int(t["replicates"].max())
    colour = policy_colour(policy)
    for c, cell in enumerate(cells):
        tc = t[(t["device"] == cell[0]) & (t["config"] == cell[1])].set_index("object").reindex(ids)
        ys = np.array([y[k] for k in ids]) + (c - (nc - 1) / 2) * bar_h
        hatch = DEVICE_HATCHES[c % len(DEVICE_HATCHES)] if nc > 1 else None
        left = np.zeros(len(ids))
        for s in states:
            w = tc[f"{s}_share"].fillna(0.0).to_numpy(float) * 100
            axes[0].barh(
                ys,
                w,
                bar_h * 0.92,
                left=left,
                color=_state_colour(s),
                edgecolor="#444444",
                linewidth=0.3,
                hatch=hatch,
            )
            left += w
        cs = tc["computed_share"].to_numpy(float) * 100
        lo, hi = (
            tc["computed_share_lo"].to_numpy(float) * 100,
            tc["computed_share_hi"].to_numpy(float) * 100,
        )
        if reps > 1 and np.isfinite(lo).any():
            ok = np.isfinite(lo)
            axes[0].errorbar(
                cs[ok],
                ys[ok],
                xerr=[cs[ok] - lo[ok], hi[ok] - cs[ok]],
                fmt="none",
                ecolor="black",
                elinewidth=0.7,
                capsize=1.5,
            )
        for yy, v in zip(ys, cs):
            if np.isfinite(v):
                axes[0].annotate(
                    f"{v:.0f}%",
                    (100, yy),
                    xytext=(3, 0),
                    textcoords="offset points",
                    va="center",
                    fontsize=6.5 if nc == 1 else 6,
                )
        for ax, col in zip(axes[1:], ("dyn_mean", "prox_mean", "age_mean")):
            ax.barh(
                ys,
                tc[col].to_numpy(float),
                bar_h * 0.92,
                color=colour,
                alpha=0.85,
                edgecolor="#444444",
                linewidth=0.3,
                hatch=hatch,
            )
    axes[0].set_xlim(0, 100)
    axes[0].set_xlabel("share of shown frames (%)")
    axes[0].set_title("computed, reused, culled", loc="left")
    for ax, title, xlabel in zip(
        axes[1:],
        ("mean dyn", "mean prox", "mean age"),
        ("dynamicity (0..1)", "proximity (0..1)", "frames since computed"),
    ):
        ax.set_title(title)
        ax.set_xlabel(xlabel, fontsize=8.5)
    axes[1].set_xlim(0, 1.05)
    axes[2].set_xlim(0, 1.05)
    axes[3].set_xlim(left=0)
    for ax in axes:
        ax.grid(axis="y", visible=False)
        for b in np.arange(len(ids) - 1) + 0.5:  # rows read apart
            ax.axhline(b, color="#DDDDDD", linewidth=0.5)
    axes[0].set_yticks(
        range(len(ids)),
        [f"{k} {names.get(k, '')}".strip() for k in ids],
        fontsize=8 if len(ids) <= 30 else 7,
    )
    axes[0].set_ylim(len(ids) - 0.5, -0.5)
    axes[0].set_ylabel("object")
    from .plots import _legend_below, _suptitle

    shown = "" if total <= len(ids) else f"; the {len(ids)} most often visible of {total} objects"
    where = (
        "" if len(all_cells) < 2 else " on " + ", ".join(cell_label(c, all_cells) for c in cells)
    )
    _suptitle(
        fig,
        f"{policy}{where}: how often each object was computed, beside the mean dyn, prox and age "
        f"(Eq. 8's terms) it had when visible{shown}",
        color=colour,
    )
    handles: list[Any] = [
        Patch(
            facecolor=_state_colour(s),
            edgecolor="#444444",
            linewidth=0.4,
            label=STATE_LABELS.get(s, f"computed on {s.upper()}"),
        )
        for s in states
    ]
    if nc > 1:
        handles += [
            Patch(
                facecolor="white",
                edgecolor="#444444",
                hatch=DEVICE_HATCHES[c % len(DEVICE_HATCHES)],
                label=cell_label(cell, all_cells),
            )
            for c, cell in enumerate(cells)
        ]
    if reps > 1:
        from matplotlib.lines import Line2D

        handles.append(
            Line2D(
                [],
                [],
                color="black",
                linewidth=0.8,
                marker="|",
                label=f"computed: 95% interval over {reps} replicates",
            )
        )
    _legend_below(fig, handles, [h.get_label() for h in handles])
    return fig


def figures(groups: Sequence[Group], table: Any | None = None) -> list[tuple[str, Any]]:
    """(policy, figure) for every policy of the grid that has object rows."""
    table = object_choices(groups) if table is None else table
    out = []
    for pol in policies_of(groups):
        f = fig_object_choices(groups, pol, table)
        if f is not None:
            out.append((pol, f))
    return out


def section(
    groups: Sequence[Group], stage: Path, fig: Callable[[str, str, str, Callable[[], Any]], list]
) -> Any:
    """The report's "Why each policy chose what it chose" section: one figure per policy (made
    through ``fig(name, title, caption, make)``, the report's figure writer) and the table
    written to ``stage / CSV_NAME``."""
    from .write import Section

    table = object_choices(groups)
    write_csv(table, stage / CSV_NAME)
    reps = int(table["replicates"].max()) if len(table) else 0
    ci = (
        " The bar across the computed share is its 95% interval over replicates."
        if reps > 1
        else ""
    )
    cap = (
        "Left: for each object (by id, with its name), the share of shown frames it was computed on each "
        "processor, reused from its last computation, visible but not drawn yet, or culled; the number is the "
        "computed share. Right: the means, over the frames it was visible, of the terms Eq. 8 ranks by: dyn (its "
        "dynamicity in the GOV, normalised by the GOV's most dynamic object), prox (how near it is) and age "
        "(frames since it was last computed). One bar per device and configuration (hatched apart)."
        + ci
        + " Averaged over replicates."
    )
    figs: list = []
    for i, pol in enumerate(policies_of(groups)):
        figs += fig(
            f"object_choices_{i}",
            f"What {pol} computed, object by object",
            cap,
            partial(fig_object_choices, groups, pol, table),
        )
    return Section(
        "Why each policy chose what it chose",
        text=(
            f"The numbers behind these figures, one row per policy, device, configuration and object, are in {CSV_NAME} "
            "beside this report (its columns: docs/outputs.md); every run's objects.csv has the frame-by-frame rows."
        ),
        figures=figs,
    )
