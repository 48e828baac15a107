"""The machine line every benchmark prints: CPU model, cores and the numba target in force."""

from __future__ import annotations

import os

from vegasim.machine import cpu_model, host_cpu_name, machine_line, numba_target


def test_the_forced_numba_target_is_the_one_named_beside_the_host(monkeypatch):
    monkeypatch.setenv("NUMBA_CPU_NAME", "haswell")
    assert numba_target() == "haswell"
    line = machine_line()
    # The bracket's flags are the host's, so a forced target must not read as if it had them.
    assert f"numba target haswell (forced; host {host_cpu_name()}" in line


def test_the_host_target_is_llvms_name_for_this_cpu(monkeypatch):
    import llvmlite.binding as llvm

    monkeypatch.delenv("NUMBA_CPU_NAME", raising=False)
    assert numba_target() == llvm.get_host_cpu_name()
    line = machine_line()
    assert line.startswith(
        f"machine: {cpu_model()}, {os.cpu_count()} cores, numba target {numba_target()}"
    )
