"""Tests of the alignment objective (alignment_objective.py): Jacobians and the state memory."""

import numpy as np
import pytest

from phasemp.learning import GaussianBasis
from phasemp.learning.alignment_objective import AlignmentObjective
from phasemp.learning.alignment_state import AlignmentState, classic_state
from phasemp.learning.regression import PaddedDemonstrations


@pytest.fixture
def problem(reaching_like):
    """Asymmetric reaching-like demonstrations with rests, and windows inside and beyond them."""
    rng = np.random.default_rng(7)
    demos = reaching_like(rng, 9, rests=(0.0, 0.5), n_dims=3)
    batch = PaddedDemonstrations.from_arrays([d.t for d in demos], [d.y for d in demos])
    state = classic_state(batch)
    state.a[:], state.b[:] = 2.0, 2.0
    state.onset += rng.uniform(-0.1, 0.3, len(demos))
    state.end -= rng.uniform(-0.1, 0.3, len(demos))
    return batch, state


def _objective(batch, variant):
    return AlignmentObjective(batch, GaussianBasis(), variant, 1.0, 1e-6, 60, True)


def _moved(state, column, h):
    """Every window's onset (column 0) or end (column 1) moved by h."""
    out = state.copy()
    (out.onset if column == 0 else out.end)[:] += h
    return out


@pytest.mark.parametrize("variant", ["samples", "mp"])
def test_the_fit_jacobian_is_the_derivative_of_the_refitted_residual(problem, variant):
    batch, state = problem
    lin = _objective(batch, variant).linearise(state)
    h = 1e-6
    for column in (0, 1):
        # Each demonstration's fit depends on its own window alone: all move at once.
        plus = _objective(batch, variant).linearise(_moved(state, column, h), distance=False)
        minus = _objective(batch, variant).linearise(_moved(state, column, -h), distance=False)
        fd = (plus.r_fit - minus.r_fit) / (2 * h)
        scale = np.abs(fd).max()
        np.testing.assert_allclose(lin.J_fit[..., column], fd, atol=1e-6 * scale)


def test_the_projected_distance_jacobian_is_the_derivative_of_the_curves(problem):
    batch, state = problem
    lin = _objective(batch, "mp").linearise(state)
    h = 1e-6
    n = len(batch.counts)
    for column in (0, 1):
        plus = _objective(batch, "mp").evaluate(_moved(state, column, h)).curves
        minus = _objective(batch, "mp").evaluate(_moved(state, column, -h)).curves
        fd = (plus - minus).reshape(n, -1) / (2 * h) / np.sqrt(60)
        np.testing.assert_allclose(lin.J_dist[..., column], fd, atol=1e-6 * np.abs(fd).max())


def test_a_state_is_remembered_by_its_values_and_a_changed_one_is_computed_afresh(problem):
    batch, state = problem
    objective = _objective(batch, "samples")
    first = objective.fit(state)
    assert objective.fit(state.copy()) is first  # the same values: the same computation
    changed = state.copy()
    changed.onset[3] += 0.05
    fresh = _objective(batch, "samples").fit(changed)
    got = objective.fit(changed)
    assert got is not first
    np.testing.assert_array_equal(got.W, fresh.W)
    # Rows other than the changed one keep their fit; row 3 does not.
    np.testing.assert_array_equal(np.delete(got.W, 3, axis=0), np.delete(first.W, 3, axis=0))
    assert not np.allclose(got.W[3], first.W[3])


def test_the_memory_is_bounded_and_forgets_the_least_recent_state(problem):
    batch, state = problem
    objective = _objective(batch, "samples")
    states = [_moved(state, 0, 0.01 * k) for k in range(5)]
    fits = [objective.fit(s) for s in states]
    assert objective.fit(states[-1]) is fits[-1]
    assert objective.fit(states[0]) is not fits[0]  # forgotten: computed again, equal
    np.testing.assert_array_equal(objective.fit(states[0]).W, fits[0].W)


def test_evaluation_and_linearisation_agree_on_a_state(problem):
    batch, state = problem
    objective = _objective(batch, "samples")
    lin = objective.linearise(state)
    evaluation = _objective(batch, "samples").evaluate(state)
    np.testing.assert_array_equal(lin.evaluation.curves, evaluation.curves)
    np.testing.assert_array_equal(lin.evaluation.fit_cost, evaluation.fit_cost)
    assert isinstance(state, AlignmentState)


def test_a_set_of_many_demonstrations_has_the_jacobians_of_its_parts(reaching_like):
    # More demonstrations than one block of the fit Jacobian: every row where it belongs.
    demos = reaching_like(np.random.default_rng(12), 150, rests=(0.0, 0.2))
    whole, part = (
        PaddedDemonstrations.from_arrays([d.t for d in ds], [d.y for d in ds])
        for ds in (demos, demos[140:])
    )
    state = classic_state(whole)
    state.a[:], state.b[:] = 2.0, 2.0
    lin = _objective(whole, "mp").linearise(state)
    part_state = AlignmentState(*(x[140:] for x in (state.a, state.b, state.onset, state.end)))
    part_lin = _objective(part, "mp").linearise(part_state)
    width = part.t.shape[1] * 2  # the part's samples (its padding is shorter)
    np.testing.assert_allclose(lin.J_fit[140:, :width], part_lin.J_fit, rtol=1e-10, atol=1e-14)
    assert not lin.J_fit[140:, width:].any()
    np.testing.assert_allclose(lin.J_dist[140:], part_lin.J_dist, rtol=1e-10, atol=1e-14)
