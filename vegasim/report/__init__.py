"""Policy comparison reports: the code behind ``vegasim compare`` and ``vegasim demo``.

- :mod:`.grid`: the run grid (policies × devices × configurations × seeds × viewpoint traces),
  keyed by content so that unchanged runs are reused, run with one progress bar.
- :mod:`.runs`: reading run directories back (one-line errors for missing files) and the
  trace.json slices.
- :mod:`.stats`: means and Student-t 95% confidence intervals over replicates.
- :mod:`.style`: one colour per policy, processor, task and object state, everywhere.
- :mod:`.plots`, :mod:`.timeline`, :mod:`.images`: the figures (matplotlib, Agg).
- :mod:`.objects`: why a policy chose what it chose (per object: computed share against
  dyn, prox, age), its figure and object_choices.csv.
- :mod:`.tables`: the headline table (paper Table 1's shape) and the detail table.
- :mod:`.write`: report.html (self-contained) and report.md with its PNGs.
- :mod:`.compare`: :func:`~.compare.compare` (run the grid, then report) and
  :func:`~.compare.build_report` (report on runs that exist).

Heavy imports (matplotlib, pandas) happen inside functions, so importing this package is cheap.
"""

from __future__ import annotations

from typing import Any

__all__ = ["compare", "build_report"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from . import compare as _c

        return getattr(_c, name)
    raise AttributeError(name)
