"""Tests of phasemp/plot.py: each function draws what it says (lines, bands, labels counted)."""

from __future__ import annotations

import io

import matplotlib
import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from phasemp.datasets import reaching
from phasemp.demonstration import Demonstration
from phasemp.errors import InvalidParameterError
from phasemp.learning.promp import ProMP
from phasemp.plot import (
    plot_covariance,
    plot_demonstrations,
    plot_distribution,
    plot_motion,
    plot_phase_profiles,
    plot_recognition,
)
from phasemp.recognition.library import MovementLibrary


@pytest.fixture(scope="module")
def data():
    return reaching(seed=1, n_train_per_class=5, n_test_per_class=1)


@pytest.fixture(scope="module")
def promp(data) -> ProMP:
    return ProMP().fit(data.by_label("mov1"))


def _legend_texts(ax) -> list[str]:
    legend = ax.get_legend()
    return [] if legend is None else [text.get_text() for text in legend.get_texts()]


def _renders(fig: Figure) -> None:
    """The figure draws to a PNG without pyplot (the Agg canvas, not the global backend)."""
    backend = matplotlib.get_backend()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=40)
    assert buffer.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"
    assert matplotlib.get_backend() == backend


def test_demonstrations_get_a_panel_per_dimension_and_a_line_per_demonstration(data) -> None:
    demos = data.train  # 4 classes x 5
    fig = plot_demonstrations(demos, unit="m")
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    for ax in fig.axes:
        assert len([line for line in ax.lines if len(line.get_xdata())]) == len(demos)
    assert _legend_texts(fig.axes[0]) == ["mov1", "mov2", "mov3", "mov4"]
    assert fig.axes[0].get_ylabel() == "y0 [m]" and fig.axes[-1].get_xlabel() == "t [s]"
    _renders(fig)


def test_demonstrations_over_phase_use_the_fitted_profiles(data, promp) -> None:
    demos = data.by_label("mov1")
    fig = plot_demonstrations(demos, over="phase", promp=promp, dims=[1])
    (ax,) = fig.axes
    drawn = [line for line in ax.lines if len(line.get_xdata())]
    assert len(drawn) == len(demos) and ax.get_xlabel() == "phase"
    for line, profile, demo in zip(drawn, promp.profiles_, demos, strict=True):
        np.testing.assert_array_equal(line.get_xdata(), profile.phase(demo.t))
        np.testing.assert_array_equal(line.get_ydata(), demo.y[:, 1])
    unlabelled = [Demonstration(d.t, d.y) for d in demos]
    assert _legend_texts(plot_demonstrations(unlabelled).axes[0]) == ["(no label)"]


def test_distribution_is_the_mean_and_a_band_of_two_standard_deviations(promp) -> None:
    fig = plot_distribution(promp, n_samples=3, rng=0, unit="m")
    assert len(fig.axes) == promp.n_dims_
    phase = np.linspace(0.0, 1.0, 200)
    std = np.sqrt(np.diagonal(promp.cov(phase), axis1=1, axis2=2))
    for j, ax in enumerate(fig.axes):
        assert len(ax.lines) == 3 + 1  # samples, mean
        mean_line = ax.lines[-1]
        np.testing.assert_allclose(mean_line.get_ydata(), promp.mean(phase)[:, j])
        (band,) = [c for c in ax.collections if isinstance(c, PolyCollection)]
        vertices = band.get_paths()[0].vertices
        assert np.isclose(vertices[:, 1].max(), (promp.mean(phase)[:, j] + 2 * std[:, j]).max())
    assert _legend_texts(fig.axes[0]) == ["mean ± 2 std", "mean"]
    _renders(fig)


def test_distribution_over_time_draws_the_demonstrations_under_it(data, promp) -> None:
    demos = data.by_label("mov1")
    t = np.linspace(0.0, 1.5, 50)  # [s]
    fig = plot_distribution(promp, t=t, demos=demos)
    for ax in fig.axes:
        assert len(ax.lines) == len(demos) + 1
        np.testing.assert_array_equal(ax.lines[-1].get_xdata(), t)
    assert fig.axes[-1].get_xlabel() == "t [s]"
    named = plot_distribution(promp, names=["x", "y"], unit="m")
    assert [ax.get_ylabel() for ax in named.axes] == ["x [m]", "y [m]"]


def test_phase_profiles_draw_one_line_per_demonstration_and_the_reference(promp) -> None:
    fig = plot_phase_profiles(promp)
    (ax,) = fig.axes
    assert len(ax.lines) == len(promp.profiles_) + 1
    assert _legend_texts(ax) == ["demonstrations", "reference"]
    phases = np.concatenate([line.get_ydata() for line in ax.lines])
    assert phases.min() >= 0.0 and phases.max() <= 1.0
    other = Figure()
    target = other.subplots()
    assert plot_phase_profiles(promp, ax=target) is other and len(target.lines) == len(ax.lines)


def test_recognition_draws_each_class_posterior_and_the_phases(data) -> None:
    library = MovementLibrary.fit({label: data.by_label(label) for label in data.labels})
    demo = data.test[0]
    result = library.recognize(demo.t, demo.y, phase_posteriors=True)
    fig = plot_recognition(result, true_phase=demo.phase)
    top, bottom = fig.axes
    assert _legend_texts(top) == list(result.labels)
    for line, k in zip(top.lines, range(len(result.labels)), strict=True):
        np.testing.assert_array_equal(line.get_ydata(), result.class_posterior[:, k])
    assert _legend_texts(bottom) == ["most likely phase", "posterior mean", "true"]
    _renders(fig)
    lean = plot_recognition(library.recognize(demo.t, demo.y))  # no posteriors: no MAP
    assert _legend_texts(lean.axes[1]) == ["posterior mean"]


def test_motion_draws_every_derivative_given_against_its_limits() -> None:
    t = np.linspace(0.0, 2.0, 100)  # [s]
    q = np.c_[np.sin(t), np.cos(t), 0.5 * t]  # [rad]
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    qddd = np.gradient(qdd, t, axis=0)
    lower, upper = np.full(3, -2.0), np.full(3, 2.5)
    fig = plot_motion(t, q, qd, qdd, qddd, limits=[(lower, upper), 1.5, None, np.ones(3)],
                      joint_names=["a", "b", "c"])  # fmt: skip
    assert len(fig.axes) == 4
    with_limits = {0: 2 * 3, 1: 2 * 3, 2: 0, 3: 2 * 3}  # dashed: lower and upper per joint
    for k, ax in enumerate(fig.axes):
        dashed = [line for line in ax.lines if line.get_linestyle() == "--"]
        assert len(ax.lines) - len(dashed) == 3 and len(dashed) == with_limits[k]
    assert sorted({float(v) for line in fig.axes[0].lines[3:] for v in line.get_ydata()}) == [
        -2.0,
        2.5,
    ]
    assert _legend_texts(fig.axes[0]) == ["a", "b", "c"]
    assert [ax.get_ylabel().split(" ")[0] for ax in fig.axes] == [
        "position",
        "velocity",
        "acceleration",
        "jerk",
    ]
    assert len(plot_motion(t, q, qd).axes) == 2
    _renders(fig)


def test_covariance_has_a_line_at_every_boundary_between_blocks(promp) -> None:
    fig = plot_covariance(promp.cov_w_, block_size=promp.basis.n_basis, block_labels=["x", "y"])
    image_axes = fig.axes[0]
    assert len(image_axes.images) == 1 and len(fig.axes) == 2  # the image and its colour bar
    assert len(image_axes.lines) == 2 * (promp.n_dims_ - 1)
    positions = sorted({line.get_xdata()[0] for line in image_axes.lines if line.get_xdata()[0] ==
                        line.get_xdata()[1]})  # fmt: skip
    assert positions == [promp.basis.n_basis - 0.5]
    assert [t.get_text() for t in image_axes.get_xticklabels()] == ["x", "y"]
    low, high = image_axes.images[0].get_clim()
    assert low == -high == -np.abs(promp.cov_w_).max()
    _renders(fig)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda p, d: plot_covariance(np.zeros((4, 3))), r"square cov of shape \(n, n\)"),
        (lambda p, d: plot_covariance(np.eye(6), block_size=4), "block_size dividing n = 6"),
        (lambda p, d: plot_demonstrations(d, over="space"), "over 'time' or 'phase'"),
        (lambda p, d: plot_demonstrations(d[:2], over="phase", promp=p), "fitted on, got 2"),
        (lambda p, d: plot_distribution(p, dims=[5]), r"dims among 0..1, got \[5\]"),
        (lambda p, d: plot_motion(np.arange(3.0), np.zeros((4, 2))), "n_steps = 3 like t"),
        (lambda p, d: plot_distribution(p, fig=plot_phase_profiles(p)), "an empty figure"),
    ],
)
def test_bad_arguments_are_refused(data, promp, call, message: str) -> None:
    with pytest.raises(InvalidParameterError, match=message):
        call(promp, data.by_label("mov1"))
