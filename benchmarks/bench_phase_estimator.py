"""Neural-network phase estimator (paper Perception, Eq. 11) on the reaching set.

Prints (never asserts), for a PhaseEstimator with the paper's layers (40, 20, 10) trained on
reaching(0).train with a library of one aligned ProMP per class:

- training time (target: at most 60 s on 2 cores), Levenberg-Marquardt steps and rejections;
- phase mean absolute error on reaching(0).test. The reference phase of a test movement is the
  one its class's model gives the complete recording: the model's profile aligned to the
  movement (Eq. 7 against the model's mean, ``profile_from_samples``), the same kind of phase the
  network was trained on. Shown beside it: the error of recognition's own phase estimate (Eq. 10
  posterior mean, "integral") and of the time-only prior (mean of p(phase | t)); also over the
  moving part only (generating phase strictly between 0 and 1: the rests are easy);
- cost per observed sample of recognition with the network ("estimate", the network's forward
  pass included) against the integral over p(phase | t), batch and streaming;
- classification error after each tenth of every test recording, network against integral
  (target: within 5 percentage points);
- many classes: the held-out phase error of the estimator with its defaults trained on the
  first 4, 8, 15 and 30 classes of strokes(0) (4 training and 3 test recordings each; the same
  first classes in every row, a library fitted with the learning layer's defaults), medians over
  the network's seeds: over all test recordings, over the test recordings of the first 4
  classes (the ones every row has), over the moving part, the same on the training
  recordings (all their windows, held-out validation ones included), and the training time.
  With ``--compare`` the same without time-warped copies (``augment=0``), with a weight decay
  of 0.01, and with as many training windows as weights (``max_rows=2721``, the primal
  Levenberg-Marquardt regime; about five times the training time).

Usage: python benchmarks/bench_phase_estimator.py [--repeats N] [--seeds N] [--compare]
  (training runs on reaching, default 1; network seeds for the many-class table, default 2)
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import NOISE_NOTE, median_seconds  # noqa: E402

from phasemp.datasets import reaching, strokes  # noqa: E402
from phasemp.demonstration import Demonstration, DemonstrationSplit  # noqa: E402
from phasemp.learning.phase_fit import profile_from_samples  # noqa: E402
from phasemp.recognition.library import MovementLibrary  # noqa: E402
from phasemp.recognition.phase_estimator import PhaseEstimator  # noqa: E402

FRACTIONS = np.linspace(0.1, 1.0, 10)
CLASS_COUNTS = (4, 8, 15, 30)


def train(lib: MovementLibrary, demos: list[Demonstration], repeats: int) -> PhaseEstimator:
    times, estimator = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        estimator = PhaseEstimator().fit(demos, lib)
        times.append(time.perf_counter() - start)
    assert estimator is not None
    h = estimator.history_
    n_steps = len(h.loss) - 1
    print(f"\ntraining on reaching(0).train ({len(demos)} movements), {estimator!r}")
    print(
        f"  network {estimator.network.sizes}, {estimator.network.n_weights} weights, "
        f"{estimator.max_rows} training windows (subsample), validation "
        f"{estimator.validation_fraction:.0%} of the movements"
    )
    print(
        f"  time: median {np.median(times):.1f} s over {repeats} run(s) (target <= 60 s); "
        f"{n_steps} accepted steps, {h.rejected} rejected, stopped by {h.stop!r}, "
        f"{np.median(times) / max(n_steps + h.rejected, 1):.2f} s per Cholesky trial"
    )
    print(
        f"  kept step {h.best}: training RMSE {np.sqrt(h.loss[h.best]):.4f}, validation RMSE "
        f"{np.sqrt(h.val_loss[h.best]):.4f} (phase units)"
    )
    return estimator


def phase_errors(lib: MovementLibrary, est: PhaseEstimator, test: list[Demonstration]) -> None:
    ref = [profile_from_samples(lib.model(d.label), d.t, d.y).phase(d.t) for d in test]
    moving = [(d.phase > 0) & (d.phase < 1) for d in test]  # type: ignore[operator]
    candidates = {
        "network (Eq. 11 input)": [est.predict(d.t, d.y) for d in test],
        "integral, posterior mean (Eq. 10)": [lib.recognize(d.t, d.y).phase_mean for d in test],
        "time only, mean of p(phase | t)": [
            lib.model(d.label).phase_distribution_.mean(d.t) for d in test
        ],
    }
    print(
        f"\nphase mean absolute error on reaching(0).test ({len(test)} movements), against each "
        "movement's class-model alignment"
    )
    print(f"  {'estimate':<36} {'all samples':>12} {'moving part':>12} {'worst movement':>15}")
    for name, phases in candidates.items():
        per_demo = [np.mean(np.abs(p - r)) for p, r in zip(phases, ref, strict=True)]
        mov = np.mean(
            np.concatenate([np.abs(p - r)[m] for p, r, m in zip(phases, ref, moving, strict=True)])
        )
        print(f"  {name:<36} {np.mean(per_demo):>12.4f} {mov:>12.4f} {np.max(per_demo):>15.4f}")


def costs(lib: MovementLibrary, est: PhaseEstimator, demo: Demonstration) -> None:
    t, y, n = demo.t, demo.y, len(demo.t)
    phases = est.predict(t, y)
    rows = {
        "network forward pass alone": lambda: est.predict(t, y),
        "integral (Eq. 9)": lambda: lib.recognize(t, y, "integral"),
        "estimate, network included (Eq. 11)": lambda: lib.recognize(t, y, "estimate", est),
        "estimate, phases given": lambda: lib.recognize(t, y, "estimate", phases),
    }
    print(
        f"\ncost per observed sample, longest test movement ({n} samples, {lib.n_classes} "
        f"classes, {len(lib.phase_grid)}-point phase grid)"
    )
    print(f"  {'':<38} {'batch [us/sample]':>18} {'stream [us/update]':>19}")

    def stream(method: str, estimator: PhaseEstimator | None, given: bool = False) -> None:
        s = lib.stream(method, estimator)
        for i in range(n):
            s.update(t[i], y[i], phases[i] if given else None)

    def latest() -> None:  # what a stream asks of the network: the newest sample's phase
        keep = est.window + 1
        for i in range(1, n + 1):
            est.estimate_latest(t[max(0, i - keep) : i], y[max(0, i - keep) : i])

    streams = {
        "network forward pass alone": latest,
        "integral (Eq. 9)": lambda: stream("integral", None),
        "estimate, network included (Eq. 11)": lambda: stream("estimate", est),
        "estimate, phases given": lambda: stream("estimate", None, True),
    }
    for name, call in rows.items():
        batch = median_seconds(call, 20, 5) / n * 1e6
        st = f"{median_seconds(streams[name], 5) / n * 1e6:>19.1f}" if name in streams else ""
        print(f"  {name:<38} {batch:>18.1f} {st}")
    print(
        "  (per stream update the network sees the newest sample's window only: "
        "PhaseEstimator.estimate_latest)"
    )


def errors(lib: MovementLibrary, est: PhaseEstimator, test: list[Demonstration]) -> None:
    print(f"\nclassification error after each tenth of the {len(test)} test recordings")
    print("  " + f"{'':<10}" + " ".join(f"{int(round(100 * f)):>5}%" for f in FRACTIONS))
    table = {}
    for name, method, phase_estimate in (
        ("integral", "integral", None),
        ("network", "estimate", est),
    ):
        posts = [lib.recognize(d.t, d.y, method, phase_estimate).predicted_labels for d in test]
        table[name] = np.array(
            [
                np.mean(
                    [
                        p[max(int(np.ceil(f * len(d.t))) - 1, 0)] != d.label
                        for p, d in zip(posts, test, strict=True)
                    ]
                )
                for f in FRACTIONS
            ]
        )
        print(f"  {name:<10}" + " ".join(f"{100 * e:>5.0f}%" for e in table[name]))
    diff = 100 * (table["network"] - table["integral"])
    print(f"  {'network - integral [pp]':<10} " + " ".join(f"{d:>+5.0f}" for d in diff))
    print(
        f"  network worse than integral by at most {max(np.max(diff), 0.0):.0f} pp (target <= 5 "
        f"pp); largest difference either way {np.max(np.abs(diff)):.0f} pp"
    )


def _phase_mae(
    lib: MovementLibrary, est: PhaseEstimator, demos: list[Demonstration], train: bool
) -> tuple[float, float]:
    """Mean absolute phase error over the recordings and over their moving part.

    The reference of a training recording is its own profile in its class's model (what the
    network was trained on), that of a test recording the model's alignment to it.
    """
    rank: dict[str, int] = {}
    errors, moving = [], []
    for d in demos:
        model = lib.model(d.label)
        if train:
            k = rank[d.label] = rank.get(d.label, -1) + 1
            ref = model.profiles_[k].phase(d.t)
        else:
            ref = profile_from_samples(model, d.t, d.y).phase(d.t)
        err = np.abs(est.predict(d.t, d.y) - ref)
        errors.append(np.mean(err))
        moving.append(err[(d.phase > 0) & (d.phase < 1)])  # type: ignore[operator]
    return float(np.mean(errors)), float(np.mean(np.concatenate(moving)))


def _first_classes(split: DemonstrationSplit, n: int) -> DemonstrationSplit:
    keep = set(split.labels[:n])
    return DemonstrationSplit(
        train=[d for d in split.train if d.label in keep],
        test=[d for d in split.test if d.label in keep],
    )


def many_classes(n_seeds: int, settings: dict[str, dict[str, Any]]) -> None:
    full = strokes(0)
    first = set(full.labels[:4])
    print(
        f"\nheld-out phase error against the number of classes, first classes of strokes(0), "
        f"medians over {n_seeds} network seed(s)"
    )
    print(
        f"  {'setting':<24} {'classes':>7} {'test':>7} {'first 4':>8} {'moving':>7} "
        f"{'train':>7} {'val MSE':>8} {'time [s]':>9}"
    )
    for name, kwargs in settings.items():
        for n in CLASS_COUNTS:
            split = _first_classes(full, n)
            lib = MovementLibrary.fit({lb: split.by_label(lb) for lb in split.labels})
            first_test = [d for d in split.test if d.label in first]
            rows = []
            for seed in range(n_seeds):
                start = time.perf_counter()
                est = PhaseEstimator(seed=seed, **kwargs).fit(split.train, lib)
                elapsed = time.perf_counter() - start
                h = est.history_
                rows.append(
                    (
                        *_phase_mae(lib, est, split.test, train=False),
                        _phase_mae(lib, est, first_test, train=False)[0],
                        _phase_mae(lib, est, split.train, train=True)[0],
                        h.val_loss[h.best],
                        elapsed,
                    )
                )
            test, mov, first4, train, val, elapsed = np.median(rows, axis=0)
            print(
                f"  {name:<24} {n:>7} {test:>7.4f} {first4:>8.4f} {mov:>7.4f} {train:>7.4f} "
                f"{val:>8.1e} {elapsed:>9.1f}"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1, help="training runs (median time)")
    parser.add_argument("--seeds", type=int, default=2, help="network seeds, many classes")
    parser.add_argument("--compare", action="store_true", help="also without time-warped copies")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    print(f"bench_phase_estimator: {NOISE_NOTE}")
    print(
        f"  load average {load:.1f} on {os.cpu_count()} cores at start, "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}"
    )
    split = reaching(0)
    lib = MovementLibrary.fit({label: split.by_label(label) for label in split.labels})
    est = train(lib, split.train, args.repeats)
    phase_errors(lib, est, split.test)
    costs(lib, est, max(split.test, key=lambda d: len(d.t)))
    errors(lib, est, split.test)
    settings: dict[str, dict[str, Any]] = {"defaults": {}}
    if args.compare:
        settings["no time-warped copies"] = {"augment": 0}
        settings["weight_decay=0.01"] = {"weight_decay": 0.01}
        settings["max_rows=2721 (n_weights)"] = {"max_rows": 2721}
    many_classes(args.seeds, settings)
    print(f"\nload average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
