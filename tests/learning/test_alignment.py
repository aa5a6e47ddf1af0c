"""Tests of the alignment and of the choices the held-out criterion makes (alignment.py)."""

import warnings

import numpy as np
import pytest

from phasemp.datasets import reaching
from phasemp.errors import InvalidParameterError, PhasempWarning
from phasemp.learning import (
    GaussianBasis,
    ProMP,
    align_demonstrations,
    alignment_cost,
    held_out_log_likelihood,
)
from phasemp.learning.alignment import ITERATIONS_PER_SHAPE, SHAPE_CANDIDATES, iteration_cap


def _arrays(demos):
    return [d.t for d in demos], [d.y for d in demos]


def _fit(demos, **kwargs):
    """A fit, its warnings recorded (not raised)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = ProMP(**kwargs).fit(demos)
    return model, [w for w in caught if issubclass(w.category, PhasempWarning)]


@pytest.fixture(scope="module")
def fits(demo_sets):
    """Per set: the default fit and its warnings, the classic fit, and the fit with shape auto."""
    out = {}
    for name, (demos, kwargs) in demo_sets.items():
        model, caught = _fit(demos, **kwargs)
        classic = ProMP(**kwargs).fit(demos, align=False)
        auto, auto_caught = _fit(demos, shape="auto", **kwargs)
        out[name] = (demos, kwargs, model, caught, classic, auto, auto_caught)
    return out


SET_NAMES = [
    "asymmetric",
    "overshoot",
    "random_rests",
    "time_scaled",
    "periodic_segments",
    "spatial_only",
    "few_many_weights",
    "arm_cut",
]


def test_alignment_recovers_the_generating_shifts_on_noiseless_model_data(rng, model_family):
    demos, d1, d2 = model_family(rng)
    result = align_demonstrations(*_arrays(demos), GaussianBasis())
    np.testing.assert_allclose(result.shifts[:, 0], d1, atol=0.01)
    np.testing.assert_allclose(result.shifts[:, 1], d2, atol=0.01)
    assert result.t_ref == pytest.approx(1.0, abs=0.01)
    assert not result.kept_classic.any()


@pytest.mark.parametrize("variant", ["samples", "mp"])
def test_both_variants_lower_the_cost_below_the_classic_normalisation(rng, variant, model_family):
    demos, _, _ = model_family(rng, noise=1e-3)
    result = align_demonstrations(*_arrays(demos), GaussianBasis(), variant=variant)
    assert result.cost < 0.5 * result.classic_cost


@pytest.mark.parametrize("name", SET_NAMES)
def test_the_returned_model_is_held_out_at_least_as_likely_as_classic_and_all_aligned(fits, name):
    demos, kwargs, model, _, classic, _, _ = fits[name]
    t, y = _arrays(demos)
    ours = held_out_log_likelihood(t, y, model.profiles_, model.basis)
    theirs = held_out_log_likelihood(t, y, classic.profiles_, classic.basis)
    assert ours >= theirs
    # The fixed default shape with every demonstration aligned is one of the options weighed.
    weighed = {c.label: c for c in model.selection_.candidates}
    all_aligned = weighed["aligned (2, 2)"]
    assert ours >= held_out_log_likelihood(t, y, all_aligned.profiles, model.basis)
    # What the selection reports is that criterion, recomputed from the profiles alone.
    assert model.selection_.best.log_likelihood == pytest.approx(ours, rel=1e-9)


@pytest.mark.parametrize("name", SET_NAMES)
def test_every_option_is_reported_with_the_criterion_at_every_shrinkage(fits, name):
    _, _, model, _, _, auto, _ = fits[name]
    for selection in (model.selection_, auto.selection_):
        values = [c.log_likelihood for c in selection.candidates]
        assert selection.best.log_likelihood == max(values)
        assert selection.candidates[0].label == "classic"
        for c in selection.candidates:
            assert len(c.shrinkages) == len(c.log_likelihoods) > 1
            assert c.log_likelihood == c.log_likelihoods.max()
            assert np.all(np.isfinite(c.held_out))
            np.testing.assert_allclose(c.held_out.sum(), c.log_likelihood, rtol=1e-9)
    assert {c.shape for c in auto.selection_.candidates} >= {(1.0, 1.0), (2.0, 2.0), (3.0, 3.0)}


@pytest.mark.parametrize("name", SET_NAMES)
def test_no_set_mixes_profile_shapes(fits, name):
    _, _, model, _, _, auto, _ = fits[name]
    for m in (model, auto):
        assert {(p.a, p.b) for p in m.profiles_} == {m.shape_}
        for c in m.selection_.candidates:
            assert {(p.a, p.b) for p in c.profiles} == {c.shape}


@pytest.mark.parametrize("name", SET_NAMES)
def test_shape_auto_is_never_below_the_fixed_default_by_the_criterion(fits, name):
    demos, _, model, _, _, auto, _ = fits[name]
    t, y = _arrays(demos)
    fixed = held_out_log_likelihood(t, y, model.profiles_, model.basis)
    assert held_out_log_likelihood(t, y, auto.profiles_, auto.basis) >= fixed


@pytest.mark.parametrize("name", SET_NAMES)
def test_the_warning_appears_exactly_when_classic_profiles_come_back(fits, name):
    _, _, model, caught, _, auto, auto_caught = fits[name]
    for m, warned in ((model, caught), (auto, auto_caught)):
        kept = m.alignment_result_.kept_classic
        assert len(warned) == (1 if kept.any() else 0)
        if kept.any():
            message = str(warned[0].message)
            assert "nats" in message
            if kept.all():
                assert "classic ProMP" in message
            else:
                assert f"{kept.sum()} of {len(kept)} demonstrations" in message


@pytest.mark.parametrize("name", SET_NAMES)
def test_every_demonstration_has_a_reason_with_its_numbers(fits, name):
    _, _, model, _, _, _, _ = fits[name]
    result = model.alignment_result_
    assert len(result.reasons) == len(model.profiles_)
    for kept, reason in zip(result.kept_classic, result.reasons, strict=True):
        assert reason.startswith(("classic", "kept classic") if kept else "aligned")
        assert "nats" in reason


def test_a_demonstration_kept_classic_spans_its_recording_with_the_sets_shape(fits):
    kept_any = False
    for demos, _, model, _, _, auto, _ in fits.values():
        for m in (model, auto):
            for kept, p, d in zip(
                m.alignment_result_.kept_classic, m.profiles_, demos, strict=True
            ):
                if kept:
                    kept_any = True
                    assert (p.delta1, p.t_end) == pytest.approx((d.t[0], d.t[-1]), abs=1e-12)
                    assert (p.a, p.b) == m.shape_
    assert kept_any  # the sets include ones where alignment does not help everywhere


@pytest.mark.parametrize("name", ["asymmetric", "overshoot", "random_rests", "time_scaled"])
def test_alignment_at_least_halves_the_weight_spread_of_reaching_like_sets(fits, name):
    _, _, model, _, classic, _, _ = fits[name]
    assert np.trace(model.cov_w_) <= 0.5 * np.trace(classic.cov_w_)


@pytest.fixture(scope="module")
def reaching_models():
    data = reaching(0)
    out = {}
    for label in data.labels:
        demos = data.by_label(label)
        out[label] = (ProMP().fit(demos, align=True), ProMP().fit(demos, align=False))
    return out


def test_on_every_reaching_class_alignment_lowers_the_cost_and_halves_the_weight_spread(
    reaching_models,
):
    for label, (aligned, classic) in reaching_models.items():
        result = aligned.alignment_result_
        assert result.cost < result.classic_cost, label
        assert np.trace(aligned.cov_w_) <= 0.5 * np.trace(classic.cov_w_), label


def test_reported_classic_cost_is_the_cost_of_the_classic_profiles(reaching_models):
    data = reaching(0)
    aligned, classic = reaching_models["mov1"]
    cost = alignment_cost(*_arrays(data.by_label("mov1")), classic.profiles_, GaussianBasis())
    assert cost == pytest.approx(aligned.alignment_result_.classic_cost, rel=1e-12)


@pytest.mark.parametrize("max_iter", [0, 1, 7, 40])
@pytest.mark.parametrize("shape", [(2.0, 2.0), "auto"])
def test_max_iter_caps_the_total_number_of_iterations(demo_sets, max_iter, shape):
    demos, _ = demo_sets["asymmetric"]
    result = align_demonstrations(*_arrays(demos), GaussianBasis(), shape=shape, max_iter=max_iter)
    assert result.n_iter <= max_iter
    assert len(result.history) <= max_iter + 3  # the start, and one entry per round's end
    if max_iter == 0:
        assert result.history.size == 1


def test_without_a_cap_the_alignment_runs_to_convergence_within_the_default(demo_sets):
    demos, _ = demo_sets["asymmetric"]
    free = align_demonstrations(*_arrays(demos), GaussianBasis(), max_iter=10_000)
    assert 0 < free.n_iter < iteration_cap(ProMP().max_iter, 1)


def test_by_default_every_shape_weighed_gets_the_iterations_of_one_shape():
    assert iteration_cap(None, 1) == ITERATIONS_PER_SHAPE
    assert iteration_cap(None, len(SHAPE_CANDIDATES)) == ITERATIONS_PER_SHAPE * len(
        SHAPE_CANDIDATES
    )
    assert iteration_cap(40, len(SHAPE_CANDIDATES)) == 40  # a given max_iter caps the total


def test_durations_stay_above_the_floor(rng, periodic_segments):
    demos = periodic_segments(rng)
    result = align_demonstrations(*_arrays(demos), GaussianBasis(), min_duration=0.6)
    for profile, demo in zip(result.profiles, demos, strict=True):
        assert profile.duration >= 0.6 * demo.duration - 1e-12


def test_progress_bar_is_shown_when_asked(rng, capsys, model_family):
    demos, _, _ = model_family(rng, n_demos=4)
    align_demonstrations(*_arrays(demos), GaussianBasis(), progress=True)
    assert "aligning" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"variant": "dtw"}, "variant one of"),
        ({"fit_weight": 0.0}, "fit_weight > 0"),
        ({"min_duration": 0.0}, r"min_duration in \(0, 1\]"),
        ({"shape": "fast"}, "shape"),
        ({"shape": (0.0, 2.0)}, "a > 0"),
        ({"max_iter": -5}, "max_iter an integer >= 0"),
        ({"max_iter": 2.5}, "max_iter an integer >= 0"),
        ({"shrinkage": 1.5}, "shrinkage"),
        ({"shrinkage": "oas"}, "shrinkage"),
    ],
)
def test_bad_alignment_settings_raise(rng, kwargs, message, model_family):
    demos, _, _ = model_family(rng, n_demos=3)
    with pytest.raises(InvalidParameterError, match=message):
        align_demonstrations(*_arrays(demos), GaussianBasis(), **kwargs)
    with pytest.raises(InvalidParameterError, match=message):
        ProMP(**{"alignment" if k == "variant" else k: v for k, v in kwargs.items()})
