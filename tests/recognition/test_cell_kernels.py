"""Tests of the compiled loops (phasemp/recognition/cell_kernels.py) against direct formulas."""

import numpy as np
import pytest
from scipy import special, stats

from phasemp.recognition.cell_kernels import activated, pruned
from phasemp.recognition.whitening import GaussianTable


def _moments(rng: np.random.Generator, k: int, g: int, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Random means (k, g, d) and covariances (k, g, d, d), positive definite, varying smoothly."""
    mean = np.cumsum(rng.normal(size=(k, g, d)), axis=1)
    a = rng.normal(size=(k, 1, d, d)) + 0.3 * rng.normal(size=(k, g, d, d))
    return mean, a @ np.swapaxes(a, -1, -2) + 0.5 * np.eye(d)


@pytest.mark.parametrize(("d", "observed"), [(1, [0]), (2, [0, 1]), (2, [1]), (3, [0, 1, 2])])
def test_a_cell_density_interpolates_every_factor_of_its_two_grid_points(d, observed):
    rng = np.random.default_rng(d + len(observed))
    k, g, n = 3, 6, 40
    mean, cov = _moments(rng, k, g, d)
    obs = np.zeros(d, dtype=bool)
    obs[observed] = True
    table = GaussianTable.from_moments(obs, mean, cov)
    y = rng.normal(scale=3.0, size=(n, d))
    klass, point = rng.integers(k, size=n), rng.integers(g - 1, size=n)
    frac = rng.uniform(size=n)
    frac[:4] = [0.0, 1.0, 0.0, 1.0]
    got = table.log_density_cells(y, (klass * (g - 1) + point)[:, None], frac[:, None])[:, 0]
    idx = np.array(observed)
    for i in range(n):
        lo, hi = (klass[i], point[i]), (klass[i], point[i] + 1)
        if frac[i] in (0.0, 1.0):  # at a grid point: the Gaussian itself
            at = lo if frac[i] == 0.0 else hi
            c = cov[at][np.ix_(idx, idx)]
            expected = stats.multivariate_normal.logpdf(y[i, idx], mean[at][idx], c)
        else:  # between: mean, sqrt(1/2) L^-1 and normaliser each linear in frac
            parts = []
            for at in (lo, hi):
                chol = np.linalg.cholesky(cov[at][np.ix_(idx, idx)])
                norm = -np.log(np.diag(chol)).sum() - 0.5 * len(idx) * np.log(2 * np.pi)
                parts.append((mean[at][idx], np.sqrt(0.5) * np.linalg.inv(chol), norm))
            m, w, c = (a + frac[i] * (b - a) for a, b in zip(*parts, strict=True))
            z = w @ (y[i, idx] - m)
            expected = c - z @ z
        assert got[i] == pytest.approx(expected, rel=1e-12, abs=1e-10)


def _state(rng: np.random.Generator, k: int, sizes: list[int], spread: float):
    """Random entries of k classes (two lumps each, then hypotheses), and their log-sums."""
    bounds = np.concatenate([[0], np.cumsum(sizes)])
    n = bounds[-1]
    onset, rate = rng.uniform(-1.0, 2.0, n), rng.uniform(0.3, 1.5, n)
    node = rng.integers(5, size=n)
    log_w = rng.normal(scale=spread, size=n)
    for a in bounds[:-1]:
        onset[a : a + 2], rate[a : a + 2], node[a : a + 2] = 0.0, 0.0, -1
    pairs = zip(bounds[:-1], bounds[1:], strict=True)
    log_total = np.array([special.logsumexp(log_w[a:b]) for a, b in pairs])
    return bounds, onset, rate, node, log_w, log_total


def test_a_pruning_keeps_each_class_mass_and_drops_only_what_its_rules_drop():
    rng = np.random.default_rng(4)
    sizes = [300, 40, 500]
    bounds, onset, rate, node, log_w, log_total = _state(rng, 3, sizes, 40.0)
    log_total[1] -= 1000.0  # class 1 out of the race: it keeps a beam of 6
    log_w[bounds[1] : bounds[2]] -= 1000.0
    t, prune, race, beam = 1.2, 60.0, 600.0, 6
    args = (t, bounds, onset, rate, node, log_w, log_total, 5, prune, race, beam)
    onset2, rate2, node2, log_w2, bounds2 = pruned(*args)
    over = (t - onset) * rate >= 1.0
    for k in range(3):
        a, b = bounds[k], bounds[k + 1]
        kept = slice(bounds2[k], bounds2[k + 1])
        assert np.all(node2[kept][:2] == -1)  # each class's group opens with its lumps
        # The kept entries carry the class's whole mass.
        assert special.logsumexp(log_w2[kept]) == pytest.approx(log_total[k], abs=1e-9)
        # Finished hypotheses went into "done"; the rest are kept exactly by the node rule.
        lw = log_w[a:b].copy()
        lw[1] = np.logaddexp(lw[1], special.logsumexp(np.where(over[a:b], lw, -np.inf)[2:]))
        live = ~over[a:b]
        live[:2] = False
        node_best = {j: lw[live & (node[a:b] == j)].max(initial=-np.inf) for j in range(5)}
        best = max([lw[0], lw[1], *node_best.values()])
        rule = np.array(
            [
                live[i]
                and lw[i] >= node_best[node[a + i]] - prune
                and node_best[node[a + i]] >= best - race
                for i in range(b - a)
            ]
        )
        rule[:2] = True
        if k == 1:  # out of the race: the lumps and the beam most likely
            rank = np.argsort(-lw, kind="stable")
            rule[rank[beam + 2 :]] = False
            rule[:2] = True
        np.testing.assert_array_equal(onset2[kept], onset[a:b][rule])
        np.testing.assert_array_equal(rate2[kept], rate[a:b][rule])
        # Up to the renormalisation, the kept log-weights are the merged ones.
        shift = log_w2[kept] - lw[rule]
        np.testing.assert_allclose(shift, shift[0], atol=1e-9)
        assert k == 1 or abs(shift[0]) < 1e-9  # an in-race class dropped next to nothing


def test_activation_splits_the_waiting_mass_over_the_new_onsets_and_rates():
    rng = np.random.default_rng(5)
    bounds, onset, rate, node, log_w, log_total = _state(rng, 2, [7, 4], 2.0)
    rates = np.array([[0.5, 1.0, 2.0], [0.4, 0.8, 1.6]])
    log_rate_prior = np.log(np.array([[0.2, 0.5, 0.3], [0.3, 0.4, 0.3]]))
    new_onsets = np.array([0.1, 0.6, 1.1])
    log_mass = np.log(np.array([[0.1, 0.2, 0.05], [0.3, 0.1, 0.1]]))
    log_tail = np.log(np.array([[0.5, 0.15], [0.6, 0.1]]))  # from the first; after the last
    out = np.array([False, True])
    t_first = 1.3  # class 0: over by then at 0.1 at rates 1 and 2, at 0.6 at rate 2
    entries = (bounds, onset, rate, node, log_w)
    prior = (new_onsets, log_mass, log_tail, rates, log_rate_prior)
    onset2, rate2, node2, log_w2, bounds2 = activated(*entries, out, t_first, *prior)
    for k in range(2):
        a, b = bounds[k], bounds[k + 1]
        new = slice(bounds2[k], bounds2[k + 1])
        n_old = b - a
        np.testing.assert_array_equal(onset2[new][:n_old], onset[a:b])  # old entries first
        np.testing.assert_array_equal(log_w2[new][2:n_old], log_w[a + 2 : b])
        evidence = log_w[a] - log_tail[k, 0]  # what "waiting" has seen, per unit of prior
        assert log_w2[new][0] == pytest.approx(log_tail[k, 1] + evidence)
        fresh = [(o, r) for o in new_onsets for r in range(3) if not (out[k] and r != 1)]
        started = [(o, r) for o, r in fresh if (t_first - o) * rates[k, r] < 1.0]
        finished = [(o, r) for o, r in fresh if (t_first - o) * rates[k, r] >= 1.0]
        assert list(zip(onset2[new][n_old:], node2[new][n_old:], strict=True)) == started
        j = {o: i for i, o in enumerate(new_onsets)}
        fresh_w = [log_mass[k, j[o]] + log_rate_prior[k, r] + evidence for o, r in started]
        np.testing.assert_allclose(log_w2[new][n_old:], fresh_w, rtol=1e-14)
        done = [log_mass[k, j[o]] + log_rate_prior[k, r] + evidence for o, r in finished]
        assert log_w2[new][1] == pytest.approx(special.logsumexp([log_w[a + 1], *done]))
        assert np.all(node2[new][:2] == -1)  # each class's group opens with its lumps
        assert len(finished) == (3 if k == 0 else 0)  # the data exercise both branches
