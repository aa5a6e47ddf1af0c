"""The path program's variables as an affine map of the whitened weights, and its linearisation.

docs/design.md, "Motions a robot executes". With the goals' phases fixed, every variable of the
path program (:mod:`phasemp.generation.path_nlp`) is linear in the weights: the weights
themselves and the configurations at the goals and on the grid, ``Psi w``. In whitened weights
``w = mean_w + L z`` (``L L^T = cov_w``) the variables are ``x = x_0 + T z``, ``T`` built once
per solve, and the Jacobian of the constraints over ``z`` is the program's Jacobian times ``T``:
what the sequential QPs of :mod:`phasemp.generation.path_sqp` step on.

Internal API of :mod:`phasemp.generation` (not re-exported).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse

from phasemp.generation.path_functions import PathFunctions
from phasemp.learning.basis import GaussianBasis

__all__ = ["Linearisation", "PathLayout", "WhitenedLine", "path_layout"]


@dataclass(frozen=True)
class PathLayout:
    """Where the variables sit in the program's ``x`` and how they follow from ``w``."""

    n_q: int
    n_basis: int
    width: float
    cartesian: np.ndarray  # indices of the goals with a configuration variable
    n_goals: int
    grid: int  # 0 without configurations on the grid
    keep: np.ndarray  # rows of g kept (not those tying configurations to the weights)
    hard: np.ndarray  # of the kept rows, the linear equalities (rest, start): never relaxed


def path_layout(
    n_q: int,
    n_basis: int,
    width: float,
    goals: tuple,
    grid: int,
    rows: tuple[np.ndarray, np.ndarray],
) -> PathLayout:
    """The layout of a program (``goals`` as in its structure, ``grid`` 0 without clearance).

    ``rows`` holds the rows of ``g`` kept and, among them, the linear equalities (a mask).
    """
    cartesian = np.array([i for i, g in enumerate(goals) if g[0] == "cartesian"], dtype=int)
    return PathLayout(n_q, n_basis, float(width), cartesian, len(goals), int(grid), *rows)


def _expand(layout: PathLayout, features: np.ndarray) -> np.ndarray:
    """D vec(q) / dw of configurations ``features @ Wt``: (n * n_q, n_w) for features (n, nb)."""
    n, eye = features.shape[0], np.eye(layout.n_q)
    out = np.einsum("jb,de->jdeb", features, eye)
    return out.reshape(n * layout.n_q, layout.n_q * layout.n_basis)


def _variables(layout: PathLayout, w: np.ndarray, phases: np.ndarray) -> np.ndarray:
    """The program's variables of weights and phases: the configurations are ``Psi w``."""
    basis = GaussianBasis(layout.n_basis, layout.width)
    Wt = w.reshape(layout.n_q, layout.n_basis).T
    parts = [w, phases]
    if layout.cartesian.size:
        parts.append((basis.features(phases[layout.cartesian]) @ Wt).ravel())
    if layout.grid:
        parts.append((basis.features(np.linspace(0.0, 1.0, layout.grid)) @ Wt).ravel())
    return np.concatenate(parts)


class WhitenedLine:
    """The program's variables as an affine map of the whitened weights, and its linearisation.

    With the goals' phases fixed, every variable is linear in ``w = mean + L z``: the weights,
    and the configurations at the goals and on the grid (``Psi w``). So ``x = x_0 + T z`` with
    ``T`` built once per solve.
    """

    def __init__(
        self, layout: PathLayout, phases: np.ndarray, prior: tuple[np.ndarray, np.ndarray]
    ) -> None:
        mean, L = prior
        self.keep = layout.keep
        self._x0 = _variables(layout, mean, phases)
        basis = GaussianBasis(layout.n_basis, layout.width)
        blocks = [L, np.zeros((layout.n_goals, L.shape[1]))]
        if layout.cartesian.size:
            blocks.append(_expand(layout, basis.features(phases[layout.cartesian])) @ L)
        if layout.grid:
            blocks.append(_expand(layout, basis.features(np.linspace(0.0, 1.0, layout.grid))) @ L)
        self._T = np.vstack(blocks)  # (n_x, n_w): dx / dz

    def x(self, z: np.ndarray) -> np.ndarray:
        """The program's variables at whitened weights ``z``, (n_x,)."""
        return self._x0 + self._T @ z

    def linearised(self, functions: PathFunctions, z: np.ndarray) -> Linearisation:
        """The kept constraints at ``z``, their Jacobian over ``z`` formed row by row on demand."""
        g, J = functions.jacobian(self.x(z))
        return Linearisation(g[self.keep], J, self._T)


class Linearisation:
    """The kept rows of the program at a point: values, and Jacobian rows over ``z`` on demand.

    A QP step needs the rows of ``dg/dz = dg/dx T`` only for the rows it can reach inside its
    trust region; forming every row took about 0.75 ms a step on the Panda with a sphere, and
    near the solution only a few dozen of some 1800 rows are within reach. ``bound`` bounds
    each row's ``|dg/dz|_1`` from above by ``|dg/dx| |T| 1`` (a sparse product), so a row whose
    gap to its bounds exceeds ``bound * radius`` cannot reach them: it is left out of the QP
    without forming its Jacobian, and is checked anyway after the step (the merit evaluates
    every row).

    Args:
        g: The kept rows' values, (n_kept,).
        J: Their Jacobian over the program's variables, sparse (n_kept, n_x).
        T: ``dx / dz``, (n_x, n_w).
    """

    def __init__(self, g: np.ndarray, J: scipy.sparse.csr_matrix, T: np.ndarray) -> None:
        self.g, self._J, self._T = g, J, T
        self.bound = np.asarray(abs(J) @ np.abs(T).sum(axis=1))

    def rows(self, rows: np.ndarray) -> np.ndarray:
        """The Jacobian over ``z`` of the kept rows ``rows``, (rows.size, n_w)."""
        return np.asarray(self._J[rows] @ self._T)
