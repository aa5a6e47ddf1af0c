"""Tests of the BLAS thread limit (phasemp/threads.py)."""

from __future__ import annotations

import subprocess
import sys
import threading

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from phasemp.datasets import reaching
from phasemp.learning.promp import ProMP
from phasemp.threads import BLAS_THREADS, blas_thread_limit, one_blas_thread


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_the_limit_holds_inside_and_the_callers_setting_comes_back() -> None:
    assert BLAS_THREADS == 1
    with threadpool_limits(2, user_api="blas"):
        assert set(_blas_threads()) == {2}
        with blas_thread_limit():
            assert set(_blas_threads()) == {1}
            with blas_thread_limit():  # nested: still one, and nothing restored early
                assert set(_blas_threads()) == {1}
            assert set(_blas_threads()) == {1}
        assert set(_blas_threads()) == {2}


def test_the_limit_is_restored_after_an_exception() -> None:
    with threadpool_limits(2, user_api="blas"):
        with pytest.raises(RuntimeError, match="boom"), blas_thread_limit():
            raise RuntimeError("boom")
        assert set(_blas_threads()) == {2}


def test_calls_from_other_threads_leave_the_setting_to_the_main_thread() -> None:
    inside, release, seen = threading.Event(), threading.Event(), []

    @one_blas_thread
    def work() -> None:
        seen.append(tuple(_blas_threads()))
        inside.set()
        release.wait(timeout=10)

    with threadpool_limits(2, user_api="blas"):
        worker = threading.Thread(target=work)
        with blas_thread_limit():
            worker.start()
            assert inside.wait(timeout=10)
            assert set(seen[0]) == {1}  # the worker runs under the main thread's limit
        assert set(_blas_threads()) == {2}  # restored by the main thread, the worker inside
        release.set()
        worker.join(timeout=10)
        assert set(_blas_threads()) == {2}  # the worker's leaving changed nothing


def test_fitting_runs_on_one_blas_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    from phasemp.learning import fitting as fitting_module

    seen = []
    fit_weights = fitting_module.fit_weights

    def spy(*args, **kwargs):
        seen.append(tuple(_blas_threads()))
        return fit_weights(*args, **kwargs)

    monkeypatch.setattr(fitting_module, "fit_weights", spy)
    with threadpool_limits(2, user_api="blas"):
        ProMP().fit(reaching(seed=0, n_train_per_class=3, n_test_per_class=0).by_label("mov1"))
        assert set(_blas_threads()) == {2}
    assert seen and all(set(threads) == {1} for threads in seen)


@pytest.mark.parametrize(("value", "expected"), [("0", "0 False"), ("3", "3 False"),
                                                 ("many", "1 True"), ("-2", "1 True")])  # fmt: skip
def test_the_environment_sets_the_count_and_a_bad_value_warns(value: str, expected: str) -> None:
    probe = (
        "import warnings\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    from phasemp.threads import BLAS_THREADS\n"
        "print(BLAS_THREADS, any('PHASEMP_BLAS_THREADS' in str(w.message) for w in caught))"
    )
    env = {"PHASEMP_BLAS_THREADS": value, "PATH": ""}
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True,
                         check=True).stdout  # fmt: skip
    assert out.strip() == expected


def test_casadis_own_openblas_is_limited_once_a_solver_has_loaded_it() -> None:
    """CasADi ships an OpenBLAS threadpoolctl does not know by name; it loads with IPOPT."""
    probe = (
        "import ctypes, glob, os, casadi\n"
        "from phasemp.generation.solver_cache import borrowed\n"
        "from phasemp.threads import blas_thread_limit\n"
        "def threads():\n"
        "    [path] = glob.glob(os.path.join(os.path.dirname(casadi.__file__),\n"
        "                                    'libcasadi-tp-openblas.so.0'))\n"
        "    return ctypes.CDLL(path).openblas_get_num_threads()\n"
        "x = casadi.SX.sym('x')\n"
        "build = lambda: casadi.nlpsol('s', 'ipopt', {'x': x, 'f': (x - 1) ** 2},\n"
        "                              {'print_time': False, 'ipopt.print_level': 0})\n"
        "with blas_thread_limit():\n"
        "    with borrowed(('probe',), build) as solver:\n"
        "        solver(x0=0.0)\n"
        "        inside = threads()\n"
        "print(inside, threads())"
    )
    env = {"OPENBLAS_NUM_THREADS": "2", "PATH": ""}
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True,
                         check=True).stdout  # fmt: skip
    assert out.split()[-2:] == ["1", "2"]
