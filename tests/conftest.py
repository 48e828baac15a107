"""Shared test fixtures: the real scene's location, an isolated cache, the CLI in-process."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
REAL_DIR = ROOT.parent / "shared" / "data" / "real"


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory):
    """Streams and ground truth go to a per-session cache, never the user's; numba's compiled
    kernels stay in the user's cache (they only depend on the source)."""
    from vegasim import _jit  # noqa: F401  (pins NUMBA_CACHE_DIR before the cache root moves)

    old = os.environ.get("VEGASIM_CACHE")
    os.environ["VEGASIM_CACHE"] = str(tmp_path_factory.mktemp("vegasim-cache"))
    yield
    if old is None:
        os.environ.pop("VEGASIM_CACHE", None)
    else:
        os.environ["VEGASIM_CACHE"] = old


@pytest.fixture
def real_scene() -> Path:
    """The real trained 3DGS scene (../shared/data/real); skips where it is absent."""
    ply = REAL_DIR / "fruit_drops_minimal.ply"
    if not ply.exists():
        pytest.skip(f"real scene not available at {REAL_DIR}")
    return REAL_DIR


@pytest.fixture
def cli(capsys):
    """Run ``vegasim ARGS...`` in-process; returns (exit code, stdout, stderr)."""
    from vegasim.cli.main import main

    def _run(*args: str) -> tuple[int, str, str]:
        code = main([str(a) for a in args])
        out = capsys.readouterr()
        return code, out.out, out.err

    return _run
