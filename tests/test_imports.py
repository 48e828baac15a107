"""Every module of the package imports on its own, whatever was imported before it.

An import cycle (a module that works only when another one was imported first) shows up
only for the user whose first import happens to be the wrong one. Each module is imported
here as the *first* vegasim module of its interpreter state: one fresh interpreter, and
before each import every ``vegasim`` module is dropped from ``sys.modules``, so the cycle
is hit exactly as a fresh ``python -c "import vegasim.x"`` would hit it (third-party
packages stay loaded: they cannot take part in a vegasim cycle, and reloading torch for
each of ~140 modules would take minutes).
"""

from __future__ import annotations

import pkgutil
import subprocess
import sys
import textwrap

import vegasim


def _modules() -> list[str]:
    names = [
        m.name
        for m in pkgutil.walk_packages(vegasim.__path__, "vegasim.")
        if m.name != "vegasim.__main__"
    ]
    return sorted(names)


def test_the_package_has_its_modules() -> None:
    names = _modules()
    for expected in (
        "vegasim.core",
        "vegasim.resources",
        "vegasim.render.fast",
        "vegasim.cli.main",
    ):
        assert expected in names
    assert len(names) > 50


def test_every_module_imports_on_its_own() -> None:
    script = textwrap.dedent(
        """
        import importlib, sys, traceback
        failed = []
        for name in sys.argv[1:]:
            for loaded in [m for m in sys.modules if m == "vegasim" or m.startswith("vegasim.")]:
                del sys.modules[loaded]
            try:
                importlib.import_module(name)
            except Exception as e:
                failed.append(f"{name}: {type(e).__name__}: {e}")
        print("\\n".join(failed))
        sys.exit(1 if failed else 0)
        """
    )
    r = subprocess.run(
        [sys.executable, "-c", script, *_modules()], capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stdout + r.stderr[-2000:]


def test_the_kernel_imports_nothing_of_the_rest() -> None:
    script = (
        "import sys, vegasim.resources; "
        "print(sorted(m for m in sys.modules if m.startswith('vegasim')))"
    )
    r = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60, check=True
    )
    assert eval(r.stdout) == ["vegasim", "vegasim.core", "vegasim.events", "vegasim.resources"]
