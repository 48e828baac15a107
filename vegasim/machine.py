"""One line that says which machine a figure came from.

Speed figures differ by 2-3x between two machines of the same cloud "kind" (an AVX-512 and an
AVX2 EPYC, say), so every benchmark prints this line first and docs/BENCHMARKS.md quotes it
beside each figure. The numba target is the one kernels are compiled for: the host's CPU
name, or ``NUMBA_CPU_NAME`` where that is set (``haswell`` checks the AVX2 path on an
AVX-512 machine).
"""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux; ``platform.processor()`` elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def simd_flags() -> str:
    """The vector extensions that matter to the kernels: ``avx512f``, ``avx512_vnni``,
    ``avx2``, ``neon``/``asimd`` (those present, best first), from ``/proc/cpuinfo``."""
    wanted = ("avx512f", "avx512_vnni", "avx_vnni", "avx2", "asimd")
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return ""
    flags: set[str] = set()
    for line in text.splitlines():
        if line.lower().startswith(("flags", "features")):
            flags.update(line.split(":", 1)[1].split())
            break
    return ",".join(f for f in wanted if f in flags)


def host_cpu_name() -> str:
    """LLVM's name for this CPU (``znver3``, ``icelake-server``, ...)."""
    try:
        import llvmlite.binding as llvm

        return str(llvm.get_host_cpu_name())
    except Exception:  # llvmlite missing or broken: say so rather than fail a benchmark
        return "unknown"


def numba_target() -> str:
    """The CPU name numba compiles for: ``NUMBA_CPU_NAME`` if set, else the host's."""
    return os.environ.get("NUMBA_CPU_NAME") or host_cpu_name()


def machine_line() -> str:
    """``machine: AMD EPYC, 2 cores, numba target znver3 (avx2), load 0.4; Python 3.11.7``.

    The flags in brackets are the host CPU's; where ``NUMBA_CPU_NAME`` forces another target
    the line says so and names the host (``numba target haswell (forced; host znver5:
    avx512f,avx2)``), since the kernels then use only the forced target's instructions."""
    try:
        load = f", load {os.getloadavg()[0]:.1f}"
    except OSError:
        load = ""
    flags = simd_flags()
    target = numba_target()
    if os.environ.get("NUMBA_CPU_NAME"):
        about = f" (forced; host {host_cpu_name()}{f': {flags}' if flags else ''})"
    else:
        about = f" ({flags})" if flags else ""
    return (
        f"machine: {cpu_model()}, {os.cpu_count()} cores, numba target {target}{about}"
        f"{load}; Python {platform.python_version()}"
    )
