"""BLAS threads: one, unless ``$EMFF_BLAS_THREADS`` says otherwise (``0`` leaves the setting alone).

The project's dense linear algebra works on matrices of tens of rows, called thousands of times a
second; OpenBLAS's worker threads cannot speed that up, but they spin between the calls, each
burning a core (measured: the closed loop used 7.1 s of CPU for 3.6 s of wall time with the default
threads, 4.2 s for 3.5 s with one), so two simulations on a 2-core machine slow each other down.
Every FMU shares its host's interpreter, hence its BLAS: the limit holds for the whole process.
"""
from __future__ import annotations

import os


def limit_blas_threads() -> None:
    """Apply the limit to every BLAS library loaded so far (call again after loading more)."""
    setting = os.environ.get("EMFF_BLAS_THREADS", "1").strip()
    if setting == "0":
        return
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # threadpoolctl is a dependency; without it BLAS keeps its default threads
        return
    threadpool_limits(limits=int(setting), user_api="blas")
