"""The path program's constraints and their Jacobian, read through CasADi's buffers.

docs/design.md, "Motions a robot executes". The sequential QPs of
:mod:`phasemp.generation.path_sqp` evaluate the program's ``g`` and ``dg/dx`` at every step;
CasADi's buffers write them into preallocated NumPy arrays, bound once per program.

Internal API of :mod:`phasemp.generation` (not re-exported).
"""

from __future__ import annotations

from typing import Any

import casadi
import numpy as np
import scipy.sparse

__all__ = ["PathFunctions"]


class PathFunctions:
    """The program's constraints and the Jacobian of some of its rows, into preallocated arrays.

    CasADi's buffers skip the conversion of its matrices to NumPy (converting the sparse
    Jacobian took longer than evaluating it); binding them took about 1.4 ms on the Panda
    with a sphere, so one instance serves every solve of its program, the parameters copied
    in by :meth:`bind`. Not shared between threads: it belongs to a borrowed program.

    Args:
        functions: ``(x, p) -> g`` and ``(x, p) -> (g, dg/dx)`` of the program.
        rows: The rows of ``g`` whose Jacobian :meth:`jacobian` returns, in order.
    """

    def __init__(
        self, functions: tuple[casadi.Function, casadi.Function], rows: np.ndarray
    ) -> None:
        constraints, jacobian = functions
        self._p = np.zeros(constraints.size1_in(1))
        self._x = np.zeros(constraints.size1_in(0))
        self.g = np.zeros(constraints.size1_out(0))
        self._keep_alive: list[Any] = []
        self._g_call = self._bind(constraints, [self.g])
        sparsity = jacobian.sparsity_out(1)
        self._jac_g = np.zeros(jacobian.size1_out(0))
        self._nonzeros = np.zeros(sparsity.nnz())
        self._jac_call = self._bind(jacobian, [self._jac_g, self._nonzeros])
        self._rows_csr = self._row_pattern(sparsity, np.asarray(rows, dtype=int))

    def _bind(self, f: casadi.Function, outputs: list[np.ndarray]) -> Any:
        buffer, call = f.buffer()
        # CasADi's wrapper takes a memoryview alone (its stub asks for the size too).
        buffer.set_arg(0, memoryview(self._x))  # type: ignore[call-arg, arg-type]
        buffer.set_arg(1, memoryview(self._p))  # type: ignore[call-arg, arg-type]
        for k, out in enumerate(outputs):
            buffer.set_res(k, memoryview(out))  # type: ignore[call-arg, arg-type]
        self._keep_alive.append(buffer)
        return call

    @staticmethod
    def _row_pattern(
        sparsity: casadi.Sparsity, rows: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, int]]:
        """Which of CasADi's column-major non-zeros make the chosen rows, in row-major order."""
        row = np.array(sparsity.row())
        col = np.repeat(np.arange(sparsity.size2()), np.diff(np.array(sparsity.colind())))
        position = np.full(sparsity.size1(), -1)
        position[rows] = np.arange(rows.size)
        chosen = np.flatnonzero(position[row] >= 0)
        order = chosen[np.lexsort((col[chosen], position[row[chosen]]))]
        indptr = np.r_[0, np.cumsum(np.bincount(position[row[order]], minlength=rows.size))]
        return order, col[order], indptr, (rows.size, sparsity.size2())

    def bind(self, p: np.ndarray) -> PathFunctions:
        """These functions at the program's parameters ``p`` (copied in; returns ``self``)."""
        self._p[:] = p
        return self

    def constraints(self, x: np.ndarray) -> np.ndarray:
        """``g(x)``, shape (n_g,) (a copy)."""
        self._x[:] = x
        self._g_call()
        return self.g.copy()

    def jacobian(self, x: np.ndarray) -> tuple[np.ndarray, scipy.sparse.csr_matrix]:
        """``g(x)`` (n_g,) and the Jacobian of the chosen rows, sparse (n_rows, n_x) (copies)."""
        self._x[:] = x
        self._jac_call()
        order, columns, indptr, shape = self._rows_csr
        return self._jac_g.copy(), scipy.sparse.csr_matrix(
            (self._nonzeros[order], columns, indptr), shape
        )
