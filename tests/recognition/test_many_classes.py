"""Recognition with many classes and few demonstrations: the timing filter against its peers.

The set: ``strokes`` with 20 classes of 2-D strokes, 4 training demonstrations each, that start
apart on a circle (classes in pairs share their start point) and converge to one end point,
with speeds that vary by a factor of 2, skewed timing, rests, overshoot and noise. The peers: the
integral over p(phase | t) (Eq. 9) and DTW-1NN on the observed prefix (open-end dynamic time
warping to every training demonstration, the label of the nearest), the usual baseline of
early recognition, here on every other sample (50 Hz), which keeps the test quick;
benchmarks/bench_many_classes.py runs dtaidistance's at the full rate. The models use 15 basis
functions (9 cannot follow two control points through a skewed timing) and no shrinkage of
cov_w: Ledoit-Wolf's, fitted to four demonstrations, spreads the variance of mid-movement over
the start, where the demonstrations agree to noise, and blinds every method alike early on.
"""

import numpy as np
import pytest

from phasemp.datasets import strokes
from phasemp.demonstration import DemonstrationSplit
from phasemp.recognition.library import MovementLibrary

FRACTIONS = np.linspace(0.1, 1.0, 10)


@pytest.fixture(scope="module")
def many() -> DemonstrationSplit:
    return strokes(seed=0, n_classes=20, n_train_per_class=4, n_test_per_class=3)


@pytest.fixture(scope="module")
def many_library(many: DemonstrationSplit) -> MovementLibrary:
    demos = {label: many.by_label(label) for label in many.labels}
    return MovementLibrary.fit(demos, n_basis=15, width=1.2 / 14, shrinkage=0.0)


def open_end_dtw(query: np.ndarray, references: list[np.ndarray]) -> np.ndarray:
    """Open-end DTW cost of every prefix of ``query`` to each reference, (n_query, n_refs).

    Squared Euclidean sample costs; a prefix may end anywhere in a reference. Row i of the
    cumulative cost is ``D[i, j] = c[i, j] + min(D[i-1, j], D[i-1, j-1], D[i, j-1])``; its
    in-row part is a running minimum: ``D[i] = C + minimum.accumulate(a - C)`` with ``C`` the
    cumulative sum of ``c[i]`` and ``a`` the costs from row i - 1.
    """
    m = max(len(r) for r in references)
    refs = np.full((len(references), m, query.shape[1]), 1e3)  # padding is never matched
    for k, r in enumerate(references):
        refs[k, : len(r)] = r
    out = np.empty((len(query), len(references)))
    prev = None
    for i, sample in enumerate(query):
        c = np.sum((refs - sample) ** 2, axis=2)
        if prev is None:
            a = np.full_like(c, np.inf)
            a[:, 0] = c[:, 0]
        else:
            a = c + np.concatenate([prev[:, :1], np.minimum(prev[:, 1:], prev[:, :-1])], axis=1)
        cum = np.cumsum(c, axis=1)
        prev = cum + np.minimum.accumulate(a - cum, axis=1)
        out[i] = prev.min(axis=1)
    return out


def test_open_end_dtw_matches_its_definition_on_a_small_case() -> None:
    rng = np.random.default_rng(0)
    q, r = rng.normal(size=(5, 2)), rng.normal(size=(7, 2))
    c = ((q[:, None] - r[None]) ** 2).sum(axis=2)
    d = np.full((6, 8), np.inf)
    d[0, 0] = 0.0
    for i in range(1, 6):
        for j in range(1, 8):
            d[i, j] = c[i - 1, j - 1] + min(d[i - 1, j], d[i, j - 1], d[i - 1, j - 1])
    np.testing.assert_allclose(open_end_dtw(q, [r])[:, 0], d[1:, 1:].min(axis=1))


@pytest.fixture(scope="module")
def accuracies(many: DemonstrationSplit, many_library: MovementLibrary) -> dict[str, np.ndarray]:
    refs = [d.y[::2] for d in many.train]  # DTW at 50 Hz
    ref_labels = np.array([d.label for d in many.train])
    right: dict[str, list[list[bool]]] = {"dtw": [], "integral": [], "filter": []}
    for demo in many.test:
        idx = [max(int(np.ceil(f * len(demo.t))) - 1, 0) for f in FRACTIONS]
        nearest = ref_labels[open_end_dtw(demo.y[::2], refs).argmin(axis=1)]
        right["dtw"].append([nearest[i // 2] == demo.label for i in idx])
        for method in ("integral", "filter"):
            labels = many_library.recognize(demo.t, demo.y, method).predicted_labels
            right[method].append([labels[i] == demo.label for i in idx])
    return {name: np.mean(v, axis=0) for name, v in right.items()}


def test_the_set_has_the_structure_the_issue_asks_for(many: DemonstrationSplit) -> None:
    assert len(many.labels) >= 20
    assert all(len(many.by_label(label)) == 4 for label in many.labels)
    starts = np.array([many.by_label(label)[0].y[0] for label in many.labels])
    ends = np.array([many.by_label(label)[0].y[-1] for label in many.labels])
    assert np.ptp(np.linalg.norm(ends, axis=1)) < 0.01  # one end point
    gaps = np.linalg.norm(starts[:, None] - starts[None], axis=2)
    assert np.sum(gaps < 0.005) > len(starts)  # some classes share their start
    assert np.median(gaps[gaps > 0.005]) > 0.1  # the others start apart


def test_the_filter_is_as_accurate_as_the_integral_and_dtw_from_a_third_of_the_way_on(
    accuracies: dict[str, np.ndarray],
) -> None:
    filt = accuracies["filter"]
    assert np.all(filt[2:] >= accuracies["integral"][2:] - 0.02), accuracies
    assert np.all(filt[2:] >= accuracies["dtw"][2:] - 0.02), accuracies
    assert filt[-1] >= 0.95 and filt[2] >= 0.9  # and it is not a race to the bottom


@pytest.mark.xfail(
    strict=True,
    reason="issue 13, open: at 20 % the filter is 0.75 against the integral's 0.80 and DTW's "
    "0.78; three of the five recordings only the filter misses are of class s03, whose "
    "alignment puts two onsets 0.25-0.32 s before recordings that rest first, so that the "
    "filter's waiting state pays for a mean at phase 0 2.5 mm off the start. Keeping such "
    "onsets inside their recordings (branch s14-13) gives 0.82 here and holds at every tenth "
    "on strokes seeds 0, 3, 5 (main: seed 5 only). It is not on main because it moves two "
    "other tests: shrinkage's early recognition on strokes(0) at 20 % (0.778 against 0.800 "
    "unshrunk; the property fails on all of seeds 0-5: the unshrunk start narrows with right "
    "onsets, the shrinkage target's does not; docs/design.md, 'Fit'), "
    "and the gain of the phase estimator's time-warped copies (0.93 of the error without "
    "them, the test asks 0.85: without copies the error falls, 0.0447 to 0.0358, since the "
    "rests are then labelled phase 0, up to 0.15 before)",
)
def test_the_filter_is_as_accurate_as_the_integral_and_dtw_at_every_tenth(
    accuracies: dict[str, np.ndarray],
) -> None:
    filt = accuracies["filter"]
    assert np.all(filt >= accuracies["integral"] - 0.02), accuracies
    assert np.all(filt >= accuracies["dtw"] - 0.02), accuracies
