"""The path program's constraints and their Jacobian, read through CasADi's buffers.

docs/design.md, "Motions a robot executes". The sequential QPs of
:mod:`phasemp.generation.path_sqp` evaluate the program's ``g`` and ``dg/dx`` at every step;
CasADi's buffers write them into preallocated NumPy arrays.

Internal API of :mod:`phasemp.generation` (not re-exported).
"""

from __future__ import annotations

from typing import Any

import casadi
import numpy as np
import scipy.sparse

__all__ = ["PathFunctions"]


class PathFunctions:
    """The program's constraints and their Jacobian, evaluated into preallocated arrays.

    CasADi's buffers skip the conversion of its matrices to NumPy (converting the sparse
    Jacobian took longer than evaluating it). One instance per solve: the buffers are not
    shared between threads.

    Args:
        functions: ``(x, p) -> g`` and ``(x, p) -> (g, dg/dx)`` of the program.
        p: The program's parameters.
    """

    def __init__(self, functions: tuple[casadi.Function, casadi.Function], p: np.ndarray) -> None:
        constraints, jacobian = functions
        self._p = np.ascontiguousarray(p, dtype=float)
        self._x = np.zeros(constraints.size1_in(0))
        self.g = np.zeros(constraints.size1_out(0))
        self._g_call = self._bind(constraints, [self.g])
        sparsity = jacobian.sparsity_out(1)
        self._jac_g = np.zeros(jacobian.size1_out(0))
        self._nonzeros = np.zeros(sparsity.nnz())
        self._jac_call = self._bind(jacobian, [self._jac_g, self._nonzeros])
        self._pattern = (np.array(sparsity.row()), np.array(sparsity.colind()), sparsity.shape)

    def _bind(self, f: casadi.Function, outputs: list[np.ndarray]) -> Any:
        buffer, call = f.buffer()
        # CasADi's wrapper takes a memoryview alone (its stub asks for the size too).
        buffer.set_arg(0, memoryview(self._x))  # type: ignore[call-arg, arg-type]
        buffer.set_arg(1, memoryview(self._p))  # type: ignore[call-arg, arg-type]
        for k, out in enumerate(outputs):
            buffer.set_res(k, memoryview(out))  # type: ignore[call-arg, arg-type]
        self._keep_alive = getattr(self, "_keep_alive", []) + [buffer]
        return call

    def constraints(self, x: np.ndarray) -> np.ndarray:
        """``g(x)``, shape (n_g,) (a copy)."""
        self._x[:] = x
        self._g_call()
        return self.g.copy()

    def jacobian(self, x: np.ndarray) -> tuple[np.ndarray, scipy.sparse.csc_matrix]:
        """``g(x)`` and its Jacobian (sparse, (n_g, n_x)) (copies)."""
        self._x[:] = x
        self._jac_call()
        row, colind, shape = self._pattern
        return self._jac_g.copy(), scipy.sparse.csc_matrix(
            (self._nonzeros.copy(), row, colind), shape
        )
