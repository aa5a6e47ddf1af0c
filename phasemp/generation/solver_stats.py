"""SolverStats: what a numerical solver (IPOPT, OSQP, ...) reported about one solve."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["SolverStats"]


@dataclass(frozen=True)
class SolverStats:
    """What a solver reported.

    Attributes:
        status: The solver's own status string (IPOPT's ``return_status``, OSQP's ``status``).
        iterations: Number of iterations.
        solve_time: Wall time of the solve (problem construction excluded), in [s].
        success: Whether the solver reported success.
        solver: Which solver: ``"ipopt"``, or ``"sqp"`` for the path program's sequential QPs
            (:mod:`phasemp.generation.path_sqp`, which report IPOPT's status strings).
    """

    status: str
    iterations: int
    solve_time: float
    success: bool
    solver: str = "ipopt"

    @classmethod
    def from_casadi(cls, solver: Any, solve_time: float) -> SolverStats:
        """The statistics of a CasADi ``nlpsol`` solver's last solve (IPOPT's fields)."""
        raw = solver.stats()
        return cls(
            str(raw["return_status"]), int(raw["iter_count"]), solve_time, bool(raw["success"])
        )
