"""Tests of the path program's buffered constraints and Jacobian rows (path_functions.py)."""

from __future__ import annotations

import casadi
import numpy as np
import pytest

from phasemp.generation.path_functions import PathFunctions


@pytest.fixture(scope="module")
def program():
    """A small program: 5 rows over 6 variables and 2 parameters, and its dense Jacobian."""
    x, p = casadi.SX.sym("x", 6), casadi.SX.sym("p", 2)
    g = casadi.vertcat(
        casadi.sin(x[0]) * x[1] + p[0], x[2] * x[3], x[4] ** 2 - p[1], x[5] * x[0], x[1] + x[2]
    )
    values = casadi.Function("g", [x, p], [g])
    jacobian = casadi.Function("jac_g", [x, p], [g, casadi.jacobian(g, x)])
    return values, jacobian


def test_the_chosen_rows_jacobian_equals_casadis_rows_in_their_order(program):
    values, jacobian = program
    rows = np.array([4, 0, 2])
    rng = np.random.default_rng(3)
    x, p = rng.normal(size=6), rng.normal(size=2)
    functions = PathFunctions(program, rows).bind(p)
    g, J = functions.jacobian(x)
    dense = np.asarray(jacobian(x, p)[1])
    np.testing.assert_allclose(J.toarray(), dense[rows], rtol=0, atol=1e-15)
    np.testing.assert_allclose(g, np.asarray(values(x, p)).ravel(), rtol=0, atol=1e-15)


def test_binding_new_parameters_changes_the_values_and_keeps_the_buffers(program):
    values, _ = program
    functions = PathFunctions(program, np.arange(5))
    x = np.linspace(0.1, 0.6, 6)
    for p in (np.array([1.0, 2.0]), np.array([-3.0, 0.5])):
        assert functions.bind(p) is functions
        np.testing.assert_allclose(functions.constraints(x), np.asarray(values(x, p)).ravel())
