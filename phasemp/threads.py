"""BLAS threads: phasemp's small-matrix numerics run on one BLAS thread, whoever calls them.

The matrices of phasemp are small (tens to a few thousand rows). OpenBLAS starts as many
threads as there are cores, and on small products those threads cost more in start-up and
contention than they gain; when other work shares the cores (a second process, a test runner)
they wait for each other and the numerics run several times slower. Measured on 2 shared
cores: ``examples/reaching_perception.py`` took 87 s with two BLAS threads and 21 s with one.

:func:`one_blas_thread` limits the BLAS libraries to :data:`BLAS_THREADS` threads for the
duration of a call, through ``threadpoolctl``, and restores the caller's setting afterwards. It
wraps a few coarse public entry points (fitting, recognising, predicting) rather than every
small function: entering the limit costs about 10 us (threadpoolctl's controller is made once;
``threadpool_limits`` itself, which inspects the loaded libraries on every call, costs about
1 ms), so per-sample calls such as a recognition stream's update are left alone. Nested calls
share one limit: the outermost sets it and restores it.

Only calls from the main thread set the limit. OpenBLAS (0.3.30, pthreads, measured here)
ignores a thread count set from any other thread, so a limit set there would not hold, and a
restore from there would be lost; calls from worker threads (an executor's) run with the count
the process has, which is one while the main thread is inside a limited call.

threadpoolctl knows OpenBLAS by its usual file names; CasADi ships its own copy
(``libcasadi-tp-openblas``, under IPOPT's MUMPS), which it would not see, so that a process
started without ``OPENBLAS_NUM_THREADS`` solved its nonlinear programs on as many BLAS threads
as cores: one of 64 hook motions planned on such worker processes differed in its last bits
from the serial plan. That copy is registered here, and :func:`notice_new_libraries` (called
after a solver is built, which is when CasADi loads it) brings the limit to libraries loaded
since the controller was made, also inside a limit that is already held.

``PHASEMP_BLAS_THREADS`` in the environment sets :data:`BLAS_THREADS` (``0``: leave the
libraries as they are). docs/design.md, "Architecture".
"""

from __future__ import annotations

import functools
import os
import threading
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, ParamSpec, TypeVar

from phasemp.errors import PhasempWarning

__all__ = [
    "BLAS_THREADS",
    "blas_thread_limit",
    "blas_threads",
    "notice_new_libraries",
    "one_blas_thread",
]

P = ParamSpec("P")
R = TypeVar("R")


def _threads_from_environment() -> int:
    text = os.environ.get("PHASEMP_BLAS_THREADS", "1").strip()
    try:
        count = int(text)
    except ValueError:
        count = -1
    if count < 0:
        warnings.warn(
            f"expected PHASEMP_BLAS_THREADS an integer >= 0, got {text!r}: one BLAS thread",
            PhasempWarning,
            stacklevel=2,
        )
        return 1
    return count


BLAS_THREADS = _threads_from_environment()
"""Threads the BLAS libraries may use inside phasemp's entry points (0: no limit)."""

_lock = threading.Lock()
_state: dict[str, Any] = {"depth": 0, "controller": None, "limits": []}
_BUNDLED_OPENBLAS = ("libcasadi-tp-openblas",)  # file name prefixes threadpoolctl lacks


@functools.cache
def _registered() -> bool:
    """Register the OpenBLAS copies that threadpoolctl does not know by name (once)."""
    from threadpoolctl import OpenBLASController, register

    class _BundledOpenBLASController(OpenBLASController):
        filename_prefixes = _BUNDLED_OPENBLAS

    register(_BundledOpenBLASController)
    return True


def _controller() -> Any:
    """The controller of the BLAS libraries loaded now, bundled OpenBLAS copies included."""
    _registered()
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


@contextmanager
def blas_thread_limit() -> Iterator[None]:
    """Limit the BLAS libraries to :data:`BLAS_THREADS` threads inside a with-block."""
    if BLAS_THREADS <= 0 or threading.current_thread() is not threading.main_thread():
        yield
        return
    with _lock:
        if _state["depth"] == 0:
            if _state["controller"] is None:
                _state["controller"] = _controller()
            limit = _state["controller"].limit(limits=BLAS_THREADS, user_api="blas")
            _state["limits"] = [limit]
        _state["depth"] += 1
    try:
        yield
    finally:
        with _lock:
            _state["depth"] -= 1
            if _state["depth"] == 0:
                for limit in reversed(_state["limits"]):  # the last one saw the others' 1s
                    limit.restore_original_limits()
                _state["limits"] = []


def notice_new_libraries() -> None:
    """Bring BLAS libraries loaded since the last look under phasemp's limit.

    Called after CasADi builds a solver (its IPOPT plugin loads CasADi's own OpenBLAS). The
    next limit sees them; inside a limit held now they are limited at once (and restored with
    it). Costs a scan of the loaded libraries, about a millisecond.
    """
    if BLAS_THREADS <= 0:
        return
    with _lock:
        if _state["controller"] is None:
            return
        _state["controller"] = _controller()
        if _state["depth"] > 0 and threading.current_thread() is threading.main_thread():
            limit = _state["controller"].limit(limits=BLAS_THREADS, user_api="blas")
            _state["limits"].append(limit)


def one_blas_thread(function: Callable[P, R]) -> Callable[P, R]:
    """Decorator: run ``function`` under :func:`blas_thread_limit`."""

    @functools.wraps(function)
    def limited(*args: P.args, **kwargs: P.kwargs) -> R:
        with blas_thread_limit():
            return function(*args, **kwargs)

    return limited


def blas_threads() -> int:
    """The number of threads the BLAS libraries of this process use now (the largest of them).

    What a worker of a batch call computes with (measured in tests and in
    ``benchmarks/bench_scale.py``); 1 when no BLAS library is loaded.
    """
    _registered()
    from threadpoolctl import threadpool_info

    counts = [int(i["num_threads"]) for i in threadpool_info() if i.get("user_api") == "blas"]
    return max(counts, default=1)
