"""The caches of :mod:`phasemp.generation`: built CasADi solvers and other built values.

Building an IPOPT solver (symbolic expressions, derivatives, sparsity) takes 50-500 ms; solving
one takes a few ms. Every program keys its solver by the structure of the problem (sizes, which
constraints exist, the robot) and passes the numbers as parameters, so one solver serves every
call of the same structure.

A solver is not thread-safe: two threads calling one ``casadi.Function`` of an ``nlpsol`` at
once crash the interpreter, and its ``stats()`` are those of whichever call ended last. So a
solver is *borrowed* (:func:`borrowed`): a thread takes an idle instance of its key, or builds a
new one, uses it alone and returns it; threads that plan at the same time each get their own
instance, and a thread pool started later reuses them. Values that are read only once built (a
collision checker, distances measured once) are *shared* (:func:`cached`). Builds run one at a
time (CasADi's symbolic core counts references without atomics), behind one lock.
docs/design.md, "Scale".
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

from phasemp.threads import notice_new_libraries

__all__ = ["borrowed", "cached", "clear_solvers"]

_T = TypeVar("_T")
_LOCK = threading.Lock()  # guards the dictionaries below, never held during a build
_BUILD = threading.RLock()  # one build at a time; a build may look up another cached value
_SHARED: OrderedDict[Hashable, Any] = OrderedDict()
_IDLE: OrderedDict[Hashable, list[Any]] = OrderedDict()
_MAX = 64  # keys kept in each cache, least recently used evicted
_STATE = {"generation": 0}  # clear_solvers() starts a new generation


def cached(key: Hashable, build: Callable[[], _T]) -> _T:
    """The value of ``key``, built by ``build()`` the first time and shared by every thread.

    Only for values that are never changed once built.
    """
    with _LOCK:
        if key in _SHARED:
            _SHARED.move_to_end(key)
            found: _T = _SHARED[key]
            return found
    with _BUILD:
        with _LOCK:  # another thread may have built it while this one waited
            if key in _SHARED:
                found = _SHARED[key]
                return found
        value = build()
        with _LOCK:
            _SHARED[key] = value
            _evict(_SHARED)
    return value


@contextmanager
def borrowed(key: Hashable, build: Callable[[], _T]) -> Iterator[_T]:
    """A solver of ``key`` for this thread alone inside the with-block.

    An idle instance is taken if there is one; otherwise ``build()`` makes a new one. On leaving
    the block the instance becomes idle again (unless :func:`clear_solvers` ran meanwhile).
    """
    with _LOCK:
        generation = _STATE["generation"]
        idle = _IDLE.get(key)
        instance = idle.pop() if idle else None
    if instance is None:
        with _BUILD:
            instance = build()
        notice_new_libraries()  # CasADi loads its own OpenBLAS with its first IPOPT solver
    try:
        yield instance
    finally:
        with _LOCK:
            if generation == _STATE["generation"]:
                _IDLE.setdefault(key, []).append(instance)
                _IDLE.move_to_end(key)
                _evict(_IDLE)


def clear_solvers() -> None:
    """Forget every built solver and value (benchmarks measure first calls with it)."""
    with _LOCK:
        _SHARED.clear()
        _IDLE.clear()
        _STATE["generation"] += 1


def _evict(cache: OrderedDict[Hashable, Any]) -> None:
    while len(cache) > _MAX:
        cache.popitem(last=False)
