"""Figures of a user's own data, models, recognitions and motions (matplotlib's object API).

Every function draws onto a new :class:`matplotlib.figure.Figure` (or into one given as
``fig=``, or into an Axes given as ``ax=``) and returns the figure; nothing touches pyplot's
global state, so no backend is switched and no window opens. Save with ``fig.savefig(path)``::

    fig = plot_distribution(promp, demos=demos)  # mean, two standard deviations, the data
    fig.savefig("results/distribution.png", dpi=120)

docs/design.md, "Plots and previews".
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from phasemp.demonstration import validate_demonstrations
from phasemp.errors import InvalidParameterError
from phasemp.rng import RNG

if TYPE_CHECKING:
    from phasemp.learning.promp import ProMP
    from phasemp.recognition.result import RecognitionResult

__all__ = [
    "plot_covariance",
    "plot_demonstrations",
    "plot_distribution",
    "plot_motion",
    "plot_phase_profiles",
    "plot_recognition",
]

_DERIVATIVES = ("position", "velocity", "acceleration", "jerk")
_UNITS = ("", "/s", "/s$^2$", "/s$^3$")


def plot_demonstrations(
    demos: Sequence[object],
    *,
    over: str = "time",
    promp: ProMP | None = None,
    dims: Sequence[int] | None = None,
    unit: str = "",
    names: Sequence[str] | None = None,
    fig: Figure | None = None,
) -> Figure:
    """Demonstrations, one panel per dimension, one line per demonstration, coloured by label.

    Args:
        demos: Demonstrations (or pairs ``(t, y)``), ``t`` in [s], ``y`` (n_steps, n_dims).
        over: ``"time"`` (each demonstration's ``t``) or ``"phase"``: the phase each sample has
            under ``promp``'s fitted profiles (``promp`` fitted on exactly these demonstrations),
            or else under the demonstrations' own ``phase``.
        promp: The ProMP fitted on ``demos``, for ``over="phase"``.
        dims: The dimensions to draw (default: all).
        unit: Unit of ``y``, for the axis labels (``"m"``, ``"rad"``).
        names: A name per dimension of ``y`` for the axis labels (default ``y0, y1, ...``).
        fig: A figure to draw into (empty); ``None``: a new one.

    Returns:
        The figure; its axes hold ``len(demos)`` lines each and a legend of the labels.
    """
    records = validate_demonstrations(demos, min_count=1)
    dims = _dims(dims, records[0].n_dims)
    if over not in ("time", "phase"):
        raise InvalidParameterError(f"expected over 'time' or 'phase', got {over!r}")
    x = _phases_of(records, promp) if over == "phase" else [d.t for d in records]
    fig, axes = _panels(fig, len(dims), height=2.2)
    labels = sorted({d.label for d in records})
    colours = {label: f"C{k % 10}" for k, label in enumerate(labels)}
    for ax, j in zip(axes, dims, strict=True):
        for d, xk in zip(records, x, strict=True):
            ax.plot(xk, d.y[:, j], color=colours[d.label], lw=0.8, alpha=0.8)
        ax.set_ylabel(_axis_label(names, j, unit))
    axes[-1].set_xlabel("t [s]" if over == "time" else "phase")
    handles = [axes[0].plot([], [], color=colours[label])[0] for label in labels]
    axes[0].legend(handles, [label or "(no label)" for label in labels], fontsize=8)
    return fig


def plot_distribution(
    promp: ProMP,
    *,
    t: ArrayLike | None = None,
    dims: Sequence[int] | None = None,
    n_samples: int = 0,
    rng: RNG = None,
    demos: Sequence[object] | None = None,
    unit: str = "",
    names: Sequence[str] | None = None,
    fig: Figure | None = None,
) -> Figure:
    """A ProMP's mean and two standard deviations per dimension, over phase or over time.

    Args:
        promp: A fitted ProMP.
        t: Times, shape (n,), in [s], read through the reference timing; ``None``: 200 phases
            from 0 to 1.
        dims: The dimensions to draw (default: all).
        n_samples: Trajectories drawn from the model, as thin lines.
        rng: Random generator or seed of the samples.
        demos: Demonstrations to draw under the distribution, in grey (over time: their ``t``;
            over phase: their fitted profiles, so ``promp`` must be fitted on them).
        unit: Unit of ``y``, for the axis labels.
        names: A name per dimension for the axis labels (default ``y0, y1, ...``).
        fig: A figure to draw into (empty); ``None``: a new one.

    Returns:
        The figure: per dimension the demonstrations, the samples, the mean (label "mean") and a
        band of two standard deviations (label "mean ± 2 std").
    """
    over_time = t is not None
    grid, mean, std, samples = _moments(promp, t, n_samples, rng)
    dims = _dims(dims, promp.n_dims_)
    fig, axes = _panels(fig, len(dims), height=2.2)
    records = validate_demonstrations(demos, min_count=1) if demos is not None else []
    x_demos = [d.t for d in records] if over_time or not records else _phases_of(records, promp)
    for ax, j in zip(axes, dims, strict=True):
        for d, xk in zip(records, x_demos, strict=True):
            ax.plot(xk, d.y[:, j], color="0.75", lw=0.6)
        for sample in samples:
            ax.plot(grid, sample[:, j], color="C1", lw=0.6, alpha=0.6)
        low, high = mean[:, j] - 2.0 * std[:, j], mean[:, j] + 2.0 * std[:, j]
        ax.fill_between(grid, low, high, color="C0", alpha=0.25, label="mean ± 2 std")
        ax.plot(grid, mean[:, j], color="C0", lw=2.0, label="mean")
        ax.set_ylabel(_axis_label(names, j, unit))
    axes[-1].set_xlabel("t [s]" if over_time else "phase")
    axes[0].legend(loc="best", fontsize=8)
    return fig


def plot_phase_profiles(
    promp: ProMP, *, t: ArrayLike | None = None, ax: Axes | None = None
) -> Figure:
    """The fitted phase profile of every demonstration (thin) and the reference timing (thick).

    Args:
        promp: A fitted ProMP.
        t: Times, shape (n,), in [s]; default 200 from 0 to the latest profile's end.
        ax: An Axes to draw into; ``None``: a new figure.

    Returns:
        The figure: one line per profile, then the reference timing (label "reference").
    """
    end = max(p.t_end for p in promp.profiles_) if promp.profiles_ else 1.0
    grid = np.linspace(0.0, end, 200) if t is None else np.asarray(t, dtype=float)
    fig, ax = _axes(ax, (5.0, 3.5))
    for k, profile in enumerate(promp.profiles_):
        ax.plot(
            grid,
            profile.phase(grid),
            color="0.6",
            lw=0.7,
            label="demonstrations" if k == 0 else None,
        )
    ax.plot(grid, promp.reference_timing_.phase(grid), color="k", lw=2.0, label="reference")
    ax.set(xlabel="t [s]", ylabel="phase", ylim=(-0.02, 1.02))
    ax.legend(loc="lower right", fontsize=8)
    return fig


def plot_recognition(
    result: RecognitionResult,
    *,
    true_phase: ArrayLike | None = None,
    fig: Figure | None = None,
) -> Figure:
    """Recognition over time: the class posterior (top) and the phase estimates (bottom).

    Args:
        result: What :meth:`~phasemp.recognition.MovementLibrary.recognize` returned.
        true_phase: The movement's actual phase, shape (n_steps,), drawn dashed when given.
        fig: A figure to draw into (empty); ``None``: a new one.

    Returns:
        The figure: one line per class labelled with its name, then the MAP (when the result
        has phase posteriors) and the posterior mean phase (and the true phase).
    """
    fig, (top, bottom) = _panels(fig, 2, height=2.4)
    for k, label in enumerate(result.labels):
        top.plot(result.t, result.class_posterior[:, k], label=label, color=f"C{k % 10}")
    top.set(ylabel="p(class | samples)", ylim=(-0.02, 1.02))
    top.legend(loc="center right", fontsize=8)
    if result.phase_map is not None:  # recognised with phase_posteriors=True
        bottom.plot(result.t, result.phase_map, color="k", label="most likely phase")
    bottom.plot(result.t, result.phase_mean, color="C0", label="posterior mean")
    if true_phase is not None:
        bottom.plot(result.t, np.asarray(true_phase, dtype=float), "k--", lw=1.0, label="true")
    bottom.set(xlabel="t [s]", ylabel="phase", ylim=(-0.02, 1.02))
    bottom.legend(loc="lower right", fontsize=8)
    return fig


def plot_motion(
    t: ArrayLike,
    q: ArrayLike,
    qd: ArrayLike | None = None,
    qdd: ArrayLike | None = None,
    qddd: ArrayLike | None = None,
    *,
    limits: Sequence[ArrayLike | tuple[ArrayLike, ArrayLike] | None] = (),
    joint_names: Sequence[str] | None = None,
    unit: str = "rad",
    fig: Figure | None = None,
) -> Figure:
    """A joint trajectory and its derivatives against their limits, one panel per derivative.

    Args:
        t: Times, shape (n_steps,), in [s].
        q: Positions, shape (n_steps, n_q), in [rad] (or ``unit``).
        qd: Velocities, same shape, in [rad/s]; a panel is drawn for each array given.
        qdd: Accelerations, same shape, in [rad/s^2].
        qddd: Jerks, same shape, in [rad/s^3].
        limits: Per panel in order (position first): ``(lower, upper)`` of shape (n_q,) each,
            a symmetric bound of shape (n_q,) or a scalar, or ``None``; drawn dashed in each
            joint's colour. Missing entries draw no limit.
        joint_names: Names of the joints for the legend (default ``q1, q2, ...``).
        unit: Unit of ``q``.
        fig: A figure to draw into (empty); ``None``: a new one.

    Returns:
        The figure: per panel one line per joint, and two dashed lines per joint with a limit.
    """
    time = np.asarray(t, dtype=float)
    series = [np.asarray(v, dtype=float) for v in (q, qd, qdd, qddd) if v is not None]
    shape = series[0].shape
    if series[0].ndim != 2 or shape[0] != len(time) or any(s.shape != shape for s in series):
        raise InvalidParameterError(
            f"expected q and its derivatives of shape (n_steps, n_q) with n_steps = {len(time)}"
            f" like t, got shapes {[s.shape for s in series]}"
        )
    names = list(joint_names) if joint_names is not None else [f"q{i + 1}" for i in range(shape[1])]
    fig, axes = _panels(fig, len(series), height=2.0)
    kept = [k for k, v in enumerate((q, qd, qdd, qddd)) if v is not None]
    for ax, k, values in zip(axes, kept, series, strict=True):
        for j in range(shape[1]):
            ax.plot(time, values[:, j], color=f"C{j % 10}", lw=1.2, label=names[j])
        bound = limits[k] if k < len(limits) else None
        if bound is not None:
            _draw_limits(ax, time, bound, shape[1])
        ax.set_ylabel(f"{_DERIVATIVES[k]} [{unit}{_UNITS[k]}]")
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(ncol=min(shape[1], 7), fontsize=7, loc="upper center")
    return fig


def plot_covariance(
    cov: ArrayLike,
    *,
    block_size: int | None = None,
    block_labels: Sequence[str] | None = None,
    unit: str = "",
    title: str | None = None,
    ax: Axes | None = None,
) -> Figure:
    """A covariance matrix on a symmetric colour scale, with lines between its blocks.

    Args:
        cov: Covariance, shape (n, n) (a ProMP's ``cov_w_``: blocks of ``n_basis`` weights per
            dimension, dimension-major).
        block_size: Rows per block (``promp.basis.n_basis``); ``None``: no blocks.
        block_labels: A name per block, shown at its middle (``robot.joint_names``).
        unit: Unit of the entries, for the colour bar (``"rad$^2$"``).
        title: Title of the axes.
        ax: An Axes to draw into; ``None``: a new figure.

    Returns:
        The figure: the image, its colour bar, and one horizontal and one vertical line at
        every boundary between two blocks.
    """
    matrix = np.asarray(cov, dtype=float)
    if matrix.ndim != 2 or matrix.shape[0] != matrix.shape[1]:
        raise InvalidParameterError(f"expected a square cov of shape (n, n), got {matrix.shape}")
    n = matrix.shape[0]
    if block_size is not None and (block_size < 1 or n % block_size):
        raise InvalidParameterError(f"expected block_size dividing n = {n}, got {block_size}")
    fig, ax = _axes(ax, (6.0, 5.0))
    vmax = float(np.abs(matrix).max()) or 1.0
    image = ax.imshow(matrix, cmap="RdBu_r", vmin=-vmax, vmax=vmax, interpolation="nearest")
    fig.colorbar(image, ax=ax, shrink=0.8, label=f"covariance [{unit}]" if unit else "covariance")
    if block_size is not None:
        edges = np.arange(block_size, n, block_size) - 0.5
        for edge in edges:
            ax.axhline(edge, color="k", lw=0.6)
            ax.axvline(edge, color="k", lw=0.6)
        if block_labels is not None:
            middles = np.arange(n // block_size) * block_size + (block_size - 1) / 2.0
            ax.set_xticks(middles, list(block_labels), rotation=90, fontsize=7)
            ax.set_yticks(middles, list(block_labels), fontsize=7)
    if title is not None:
        ax.set_title(title)
    return fig


def _moments(
    promp: ProMP, t: ArrayLike | None, n_samples: int, rng: RNG
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The grid (times [s] or phases), mean and standard deviation (n, n_dims), samples."""
    if t is None:
        grid = np.linspace(0.0, 1.0, 200)
        mean, cov = promp.mean(grid), promp.cov(grid)
        samples = promp.sample(n_samples, grid, rng=rng) if n_samples else np.empty((0,))
    else:
        grid = np.asarray(t, dtype=float)
        mean, cov = promp.mean(t=grid), promp.cov(t=grid)
        samples = promp.sample(n_samples, t=grid, rng=rng) if n_samples else np.empty((0,))
    std = np.sqrt(np.clip(np.diagonal(cov, axis1=1, axis2=2), 0.0, None))
    return grid, mean, np.asarray(std), samples


def _draw_limits(ax: Axes, time: np.ndarray, bound: object, n_q: int) -> None:
    """Dashed lines at each joint's lower and upper limit, in the joint's colour."""
    if isinstance(bound, tuple) and len(bound) == 2:
        lower, upper = (np.broadcast_to(np.asarray(b, dtype=float), (n_q,)) for b in bound)
    else:
        upper = np.broadcast_to(np.asarray(bound, dtype=float), (n_q,))
        lower = -upper
    for j in range(n_q):
        for value in (lower[j], upper[j]):
            ax.plot(time[[0, -1]], [value, value], color=f"C{j % 10}", ls="--", lw=0.8)


def _phases_of(records: Sequence[object], promp: ProMP | None) -> list[np.ndarray]:
    """Each demonstration's phases: under ``promp``'s profiles, or its own ``phase``."""
    if promp is not None:
        if len(promp.profiles_) != len(records):
            raise InvalidParameterError(
                f"expected the {len(promp.profiles_)} demonstrations the ProMP was fitted on, "
                f"got {len(records)}"
            )
        return [p.phase(d.t) for p, d in zip(promp.profiles_, records, strict=True)]  # type: ignore[attr-defined]
    phases = [getattr(d, "phase", None) for d in records]
    if any(p is None for p in phases):
        raise InvalidParameterError(
            "expected a promp or demonstrations with a phase to draw over phase, got neither"
        )
    return phases  # type: ignore[return-value]


def _axis_label(names: Sequence[str] | None, j: int, unit: str) -> str:
    name = f"y{j}" if names is None else str(names[j])
    return name + (f" [{unit}]" if unit else "")


def _dims(dims: Sequence[int] | None, n_dims: int) -> list[int]:
    if dims is None:
        return list(range(n_dims))
    chosen = list(dims)
    bad = [j for j in chosen if not isinstance(j, int | np.integer) or not 0 <= j < n_dims]
    if bad or not chosen:
        raise InvalidParameterError(f"expected dims among 0..{n_dims - 1}, got {chosen!r}")
    return chosen


def _panels(fig: Figure | None, n: int, height: float) -> tuple[Figure, list[Axes]]:
    """``n`` axes in a column sharing x, on a new figure or an empty one given."""
    if fig is None:
        fig = Figure(figsize=(7.0, 0.8 + height * n), layout="constrained")
    elif fig.axes:
        raise InvalidParameterError("expected an empty figure to draw into, got one with axes")
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    return fig, list(axes)


def _axes(ax: Axes | None, size: tuple[float, float]) -> tuple[Figure, Axes]:
    if ax is not None:
        figure = ax.get_figure()
        assert isinstance(figure, Figure)
        return figure, ax
    fig = Figure(figsize=size, layout="constrained")
    return fig, fig.subplots()
