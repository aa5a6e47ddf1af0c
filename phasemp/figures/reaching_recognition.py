"""Paper Fig. 5: movement and phase recognition on the reaching test set, three methods."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from phasemp.datasets import reaching
from phasemp.demonstration import Demonstration
from phasemp.learning.phase_fit import profile_from_samples
from phasemp.recognition.library import MovementLibrary
from phasemp.recognition.result import RecognitionResult

DT = 0.01  # sampling step of the reaching set [s]
METHODS = (
    ("integral", "integral over p(phase | t) (Eq. 9-10)"),
    ("filter", "phase filter (forward HMM)"),
    ("estimate", "oracle phase estimate (Eq. 11)"),
)
# Names in the table: the "estimate" here is the oracle (each test movement's own aligned
# profile), not a phase estimator; its phase errors are near 0 by construction.
TABLE_NAMES = {"integral": "integral", "filter": "filter", "estimate": "oracle estimate"}


def run(out_dir: Path) -> dict[str, float]:
    """Draw Fig. 5 into ``out_dir``; return accuracies and phase errors of each method."""
    out_dir.mkdir(parents=True, exist_ok=True)
    split = reaching(seed=0)
    library = MovementLibrary.fit({label: split.by_label(label) for label in split.labels})
    test = split.test
    # Phase of each test movement under its own class: its profile aligned to the recording
    # (Eq. 7 against the class mean). It stands in for a perfect phase estimator in Eq. 11.
    aligned = [profile_from_samples(library.model(d.label), d.t, d.y).phase(d.t) for d in test]
    results = {
        method: [
            library.recognize(
                d.t, d.y, method, ref if method == "estimate" else None, phase_posteriors=True
            )
            for d, ref in zip(test, aligned, strict=True)
        ]
        for method, _ in METHODS
    }
    numbers: dict[str, float] = {}
    half = 0.5 * float(np.mean([d.duration for d in test]))  # [s]
    for method, res in results.items():
        name = TABLE_NAMES[method]
        numbers[f"{name} accuracy at the end"] = _accuracy_at(res, test, np.inf)
        numbers[f"{name} accuracy at half the mean duration"] = _accuracy_at(res, test, half)
        numbers[f"{name} phase MAE vs aligned profile"] = _mae(res, aligned)
        gen = [d.phase for d in test if d.phase is not None]
        numbers[f"{name} phase MAE vs generating progress"] = _mae(res, gen)
    _figure(out_dir / "fig5_reaching_recognition.png", results, test)
    return numbers


def _accuracy_at(results: list[RecognitionResult], test: list[Demonstration], t: float) -> float:
    """Fraction right at time t (a movement that ended earlier counts with its last sample)."""
    right = [
        r.predicted_labels[min(int(np.searchsorted(d.t, t, side="right")), len(d.t)) - 1] == d.label
        for r, d in zip(results, test, strict=True)
    ]
    return float(np.mean(right))


def _mae(results: list[RecognitionResult], reference: list[np.ndarray]) -> float:
    errors = [np.mean(np.abs(r.phase_mean - p)) for r, p in zip(results, reference, strict=True)]
    return float(np.mean(errors))


def _error_over_time(
    results: list[RecognitionResult], test: list[Demonstration]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times [s], classification error of the movements still running, and their number."""
    n_max = max(len(d.t) for d in test)
    wrong = np.zeros(n_max)
    running = np.zeros(n_max)
    for r, d in zip(results, test, strict=True):
        labels = np.array(r.predicted_labels)
        wrong[: len(d.t)] += labels != d.label
        running[: len(d.t)] += 1
    return np.arange(n_max) * DT, wrong / running, running


def _figure(
    path: Path, results: dict[str, list[RecognitionResult]], test: list[Demonstration]
) -> None:
    fig = Figure(figsize=(11, 7.5))
    axes = fig.subplots(2, 2)
    ax = axes[0, 0]
    for method, label in METHODS:
        t, error, running = _error_over_time(results[method], test)
        ax.plot(t, 100 * error, label=label)
    ax.set(xlabel="t [s]", ylabel="classification error [%]", ylim=(0, 80))
    ax.set_title("(a) error over time, test set")
    ax.legend(loc="lower left", fontsize=8)
    twin = ax.twinx()
    twin.plot(t, running, color="tab:gray", ls=":", label="movements still running")
    twin.set_ylabel("movements still running", color="tab:gray")
    for ax, letter, (method, label) in zip(axes.ravel()[1:], "bcd", METHODS, strict=True):
        phases = [r.phase_map for r in results[method] if r.phase_map is not None]
        for d, phase in zip(test, phases, strict=True):
            ax.plot(d.t, phase, color="0.7", lw=0.6)
        n_max = max(len(p) for p in phases)
        padded = np.full((len(phases), n_max), np.nan)
        for i, p in enumerate(phases):
            padded[i, : len(p)] = p
        ax.plot(np.arange(n_max) * DT, np.nanmean(padded, axis=0), "k", lw=2, label="average")
        ax.set(xlabel="t [s]", ylabel="most likely phase", ylim=(-0.02, 1.02))
        ax.set_title(f"({letter}) estimated phases: {label}", fontsize=10)
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
