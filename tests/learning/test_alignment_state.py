"""Tests of the alignment's states and starts (alignment_state.py)."""

import numpy as np
import pytest

from phasemp.learning.alignment_state import _row_quantile, detected_state
from phasemp.learning.regression import PaddedDemonstrations


@pytest.mark.parametrize("seed", range(5))
def test_the_row_quantile_is_numpys_nanpercentile_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    n_rows, n_cols = rng.integers(1, 9), rng.integers(1, 60)
    values = rng.normal(size=(n_rows, n_cols)) * 10.0 ** rng.integers(-8, 8)
    counts = rng.integers(1, n_cols + 1, n_rows)
    valid = np.arange(n_cols)[None, :] < counts[:, None]
    for q in (0.1, 0.5, 0.93):
        expected = np.nanpercentile(np.where(valid, values, np.nan), 100 * q, axis=1)
        np.testing.assert_array_equal(_row_quantile(values, valid, q)[:, 0], expected)


def test_detected_windows_cover_the_movement_between_its_rests(reaching_like):
    rng = np.random.default_rng(11)
    demos = reaching_like(rng, 8, asymmetric=False, rests=(0.2, 0.5))
    batch = PaddedDemonstrations.from_arrays([d.t for d in demos], [d.y for d in demos])
    state = detected_state(batch, 2.0, 2.0, level=0.1)
    # Every recording rests at least 0.2 s before and after: the windows start after the
    # first sample and end before the last, and last about as long as a movement (0.6-1.2 s).
    assert np.all(state.onset > batch.t_first + 0.1)
    assert np.all(state.end < batch.t_last - 0.1)
    assert np.all((state.end - state.onset > 0.4) & (state.end - state.onset < 1.6))
