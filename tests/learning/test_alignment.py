import numpy as np
import pytest

from phasemp.datasets import reaching
from phasemp.errors import InvalidParameterError
from phasemp.learning import GaussianBasis, ProMP, align_demonstrations, alignment_cost


def _arrays(demos):
    return [d.t for d in demos], [d.y for d in demos]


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


@pytest.mark.parametrize("make", ["periodic_segments", "spatial_only"])
@pytest.mark.parametrize("shape", [(2.0, 2.0), "auto"])
def test_alignment_never_trades_the_fit_for_a_smaller_distance(rng, make, shape, request):
    demos = request.getfixturevalue(make)(rng)
    aligned = ProMP(shape=shape).fit(demos, align=True)
    classic = ProMP().fit(demos, align=False)
    assert np.all(aligned.residuals_ <= classic.residuals_)
    assert np.trace(aligned.cov_w_) <= np.trace(classic.cov_w_)


def test_a_distance_dominated_objective_still_fits_every_demo_as_well_as_classic(
    rng, periodic_segments
):
    # With (almost) no fit term the windows are free to shrink and clip; the safeguard holds.
    demos = periodic_segments(rng)
    result = align_demonstrations(*_arrays(demos), GaussianBasis(), fit_weight=1e-9)
    classic = ProMP().fit(demos, align=False)
    assert np.all(result.residuals <= classic.residuals_ + 1e-15)


def test_the_data_can_choose_the_profile_shape(rng, model_family):
    demos, _, _ = model_family(rng)
    result = align_demonstrations(*_arrays(demos), GaussianBasis(), shape="auto")
    assert result.shape == (2.0, 2.0)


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
    "kwargs",
    [
        {"variant": "dtw"},
        {"fit_weight": 0.0},
        {"min_duration": 0.0},
        {"shape": "fast"},
        {"shape": (0.0, 2.0)},
    ],
)
def test_bad_alignment_settings_raise(rng, kwargs, model_family):
    demos, _, _ = model_family(rng, n_demos=3)
    with pytest.raises(InvalidParameterError):
        align_demonstrations(*_arrays(demos), GaussianBasis(), **kwargs)
