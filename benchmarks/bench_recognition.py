"""Movement and phase recognition, and prediction: speed and accuracy on the reaching set.

Speed: cost per observed sample for 4 classes, 2-D, a 101-point phase grid, batch and streaming,
next to a straightforward numpy loop over samples and classes (Eq. 9). Accuracy on reaching(0)
(one ProMP per class fitted on .train with align=True, evaluated on .test), for the methods
"integral" (the paper's Eq. 9-10), "filter" (the phase filter) and "estimate" (Eq. 11 fed the
phases of each test movement's own aligned profile: an oracle phase estimator): classification
accuracy at 10 %, ..., 100 % of each recording and at half the mean duration; mean absolute
phase error against the generating progress and against each test movement's aligned profile;
prediction RMSE of the rest of a movement observed up to its middle, against the unconditioned
mean.
"""

import os
import sys
import time
from collections.abc import Callable

import numpy as np
from scipy.special import logsumexp

from phasemp.datasets import reaching
from phasemp.demonstration import Demonstration
from phasemp.learning.phase_fit import profile_from_samples
from phasemp.recognition.library import MovementLibrary
from phasemp.recognition.prediction import predict

REPEATS = 30
FRACTIONS = np.linspace(0.1, 1.0, 10)
METHODS = ("integral", "filter", "estimate")


def median_seconds(call: Callable[[], object], repeats: int = REPEATS) -> float:
    call()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def reference_log_likelihood(lib: MovementLibrary, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Eq. 9 with a plain loop over samples and classes: per-sample log p(y_n | k), (n, K)."""
    grid = lib.phase_grid
    covs = lib.evidence.observation.covs
    inv, logdet = np.linalg.inv(covs), np.linalg.slogdet(2 * np.pi * covs)[1]
    out = np.empty((len(t), lib.n_classes))
    for n in range(len(t)):
        for k, model in enumerate(lib.models):
            r = y[n] - lib.means[k]  # (n_phase, n_dims)
            log_n = -0.5 * (np.einsum("ja,jab,jb->j", r, inv[k], r) + logdet[k])
            with np.errstate(divide="ignore"):
                log_w = np.log(model.phase_distribution_.weights(t[n : n + 1], grid)[0])
            out[n, k] = logsumexp(log_n + log_w)
    return out


def speed(lib: MovementLibrary, demo: Demonstration) -> None:
    t, y = demo.t, demo.y
    n = len(t)
    dims = f"{lib.n_classes} classes, {lib.n_dims}-D, {len(lib.phase_grid)} phases"
    print(f"\nspeed: {dims}, a trajectory of {n} samples")
    raw = MovementLibrary(list(zip(lib.labels, lib.models, strict=True)), outlier_probability=0.0)
    ours = np.diff(np.vstack([raw.log_prior, raw.recognize(t, y).log_evidence]), axis=0)
    diff = np.abs(ours - reference_log_likelihood(lib, t, y)).max()
    print(f"  batch vs the reference loop: max |log p(y_n | k) difference| = {diff:.1e}")
    ref = median_seconds(lambda: reference_log_likelihood(lib, t, y), 5) / n * 1e6
    phases = lib.recognize(t, y).phase_mean
    print(f"  {'method':<10} {'batch [us/sample]':>18} {'stream [us/update]':>19}")
    for method in METHODS:
        est = phases if method == "estimate" else None

        def run_batch(m: str = method, e: np.ndarray | None = est) -> None:
            lib.recognize(t, y, m, e)

        def run_stream(m: str = method, e: np.ndarray | None = est) -> None:
            s = lib.stream(m)
            for i in range(n):
                s.update(t[i], y[i], None if e is None else e[i])

        batch = median_seconds(run_batch) / n * 1e6
        stream = median_seconds(run_stream, 10) / n * 1e6
        print(f"  {method:<10} {batch:>18.1f} {stream:>19.1f}")
    print(f"  {'reference':<10} {ref:>18.1f}   (loop over samples x classes, integral)")


def label_at(result: object, demo: Demonstration, index: int) -> bool:
    return result.predicted_labels[index] == demo.label  # type: ignore[attr-defined]


def accuracy(lib: MovementLibrary, test: list[Demonstration], aligned: list[np.ndarray]) -> None:
    half_time = 0.5 * np.mean([d.duration for d in test])
    head = " ".join(f"{int(round(100 * f)):>4}%" for f in FRACTIONS)
    print(f"  {'method':<10} {head} {'half':>5}  {'|dphase| gen.':>13} {'aligned':>8}")
    for method in METHODS:
        results = [
            lib.recognize(d.t, d.y, method, a if method == "estimate" else None)
            for d, a in zip(test, aligned, strict=True)
        ]
        pairs = list(zip(results, test, strict=True))
        accs = [
            np.mean([label_at(r, d, max(int(np.ceil(f * len(d.t))) - 1, 0)) for r, d in pairs])
            for f in FRACTIONS
        ]
        half = np.mean(
            [label_at(r, d, int(np.searchsorted(d.t, half_time, "right")) - 1) for r, d in pairs]
        )
        gen = np.mean([np.mean(np.abs(r.phase_mean - d.phase)) for r, d in pairs])
        ali = np.mean(
            [np.mean(np.abs(r.phase_mean - a)) for r, a in zip(results, aligned, strict=True)]
        )
        row = " ".join(f"{100 * a:>4.0f}%" for a in accs)
        print(f"  {method:<10} {row} {100 * half:>4.0f}%  {gen:>13.4f} {ali:>8.4f}")


def middle_index(demo: Demonstration) -> int:
    """First sample at or after the middle (in time) of the movement proper."""
    assert demo.phase is not None
    moving = np.flatnonzero((demo.phase > 0) & (demo.phase < 1))
    return int(np.searchsorted(demo.t, 0.5 * (demo.t[moving[0]] + demo.t[moving[-1]])))


def prediction(lib: MovementLibrary, test: list[Demonstration]) -> None:
    cuts = (("middle of the movement", middle_index), ("half of the recording", None))
    for cut_name, cut in cuts:
        for method in ("integral", "filter"):
            pred, base, right = [], [], []
            for d in test:
                h = cut(d) if cut is not None else len(d.t) // 2
                p = predict(lib, d.t[:h], d.y[:h], t_future=d.t[h:], method=method)
                uncond = lib.model(d.label).mean(t=d.t[h:])
                pred.append(np.sqrt(np.mean((p.mean - d.y[h:]) ** 2)))
                base.append(np.sqrt(np.mean((uncond - d.y[h:]) ** 2)))
                right.append(p.label == d.label)
            ratio = np.mean(pred) / np.mean(base)
            print(
                f"  {cut_name:<23} {method:<9} RMSE {np.mean(pred):.4f} m, unconditioned mean "
                f"{np.mean(base):.4f} m, ratio {ratio:.3f}, label right {np.mean(right):.0%}"
            )


def main() -> None:
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(
        f"bench_recognition: medians of repeated runs, wall clock (python "
        f"{sys.version.split()[0]}, load average {load} on {os.cpu_count()} cpus)"
    )
    split = reaching(0)
    start = time.perf_counter()
    lib = MovementLibrary.fit({label: split.by_label(label) for label in split.labels})
    print(f"library fit on reaching(0).train: {time.perf_counter() - start:.2f} s")
    test = split.test
    speed(lib, max(test, key=lambda d: len(d.t)))
    aligned = [profile_from_samples(lib.model(d.label), d.t, d.y).phase(d.t) for d in test]
    half = 0.5 * np.mean([d.duration for d in test])
    print(
        f"\naccuracy on reaching(0).test ({len(test)} movements), at fractions of each "
        f"recording and at half the mean duration ({half:.3f} s); 'estimate' = oracle phases"
    )
    accuracy(lib, test, aligned)
    print("\nprediction of the rest of each test movement (models as fitted)")
    prediction(lib, test)
    d = test[0]
    h = middle_index(d)
    cost = median_seconds(lambda: predict(lib, d.t[:h], d.y[:h], n_samples=20, rng=0), 10)
    print(f"  cost of one prediction ({h} observed samples, 20 drawn): {cost * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
