"""Many classes, few demonstrations: the timing filter against the integral, the network and DTW.

Prints (never asserts), on strokes(0) (30 classes of 2-D strokes, 4 training and 3 test
recordings each, 100 Hz) and on reaching(0) (4 classes, 25 and 25):

- accuracy after each tenth of every test recording for "integral" (Eq. 9), "filter" (the
  timing filter), "estimate" (Eq. 11 with a PhaseEstimator trained on all classes' training
  recordings) and DTW-1NN on the observed prefix (open-end DTW, squared Euclidean sample cost,
  dtaidistance's C implementation, to every training recording; the label of the nearest);
- cost per observed sample, 30 classes, 2-D, batch and stream, for integral, filter and
  estimate (network included), and the cost of one query (the prefix at half a recording
  against every class) for each method and for DTW-1NN, with the same-run ratio to DTW's;
- our numpy open-end DTW (tests/recognition/test_many_classes.py) against dtaidistance's.

The strokes libraries are fitted twice: with the learning layer's defaults (9 basis
functions, Ledoit-Wolf shrinkage) and with the settings of the many-class test (15 basis
functions, no shrinkage).

Usage: python benchmarks/bench_many_classes.py [--repeats N]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
from dtaidistance import dtw_ndim

sys.path.insert(0, str(Path(__file__).parent))
from _timing import NOISE_NOTE, median_seconds  # noqa: E402

from phasemp.datasets import reaching, strokes  # noqa: E402
from phasemp.demonstration import Demonstration, DemonstrationSplit  # noqa: E402
from phasemp.recognition.library import MovementLibrary  # noqa: E402
from phasemp.recognition.phase_estimator import PhaseEstimator  # noqa: E402

FRACTIONS = np.linspace(0.1, 1.0, 10)
TEST_SETTINGS = {"n_basis": 15, "width": 1.2 / 14, "shrinkage": 0.0}


def tenths(demo: Demonstration) -> list[int]:
    return [max(int(np.ceil(f * len(demo.t))) - 1, 0) for f in FRACTIONS]


def dtw_prefix_costs(query: np.ndarray, refs: list[np.ndarray]) -> np.ndarray:
    """dtaidistance's open-end DTW of every prefix of query to each ref, (n_query, n_refs)."""
    out = np.empty((len(query), len(refs)))
    for k, ref in enumerate(refs):
        _, paths = dtw_ndim.warping_paths_fast(query, ref)
        out[:, k] = paths[1:, 1:].min(axis=1)
    return out


def dtw_accuracy(split: DemonstrationSplit) -> np.ndarray:
    refs = [d.y for d in split.train]
    labels = np.array([d.label for d in split.train])
    right = []
    for demo in split.test:
        nearest = labels[dtw_prefix_costs(demo.y, refs).argmin(axis=1)]
        right.append([nearest[i] == demo.label for i in tenths(demo)])
    return np.mean(right, axis=0)


def method_accuracy(
    lib: MovementLibrary, test: list[Demonstration], method: str, est: object = None
) -> np.ndarray:
    right = []
    for demo in test:
        labels = lib.recognize(demo.t, demo.y, method, est).predicted_labels  # type: ignore[arg-type]
        right.append([labels[i] == demo.label for i in tenths(demo)])
    return np.mean(right, axis=0)


def accuracy_table(name: str, split: DemonstrationSplit, libs: dict[str, MovementLibrary]) -> None:
    print(f"\naccuracy on {name}.test ({len(split.test)} recordings) after each tenth")
    head = " ".join(f"{int(round(100 * f)):>5}%" for f in FRACTIONS)
    print(f"  {'method':<34} {head}")
    start = time.perf_counter()
    rows = {"DTW-1NN (dtaidistance, open end)": dtw_accuracy(split)}
    dtw_time = time.perf_counter() - start
    for setting, lib in libs.items():
        start = time.perf_counter()
        est = PhaseEstimator().fit(split.train, lib)
        train_time = time.perf_counter() - start
        for method in ("integral", "filter", "estimate"):
            acc = method_accuracy(lib, split.test, method, est if method == "estimate" else None)
            rows[f"{method} ({setting})"] = acc
        h = est.history_
        print(
            f"  [{setting}: network trained in {train_time:.0f} s, training MSE "
            f"{h.loss[h.best]:.1e}, validation MSE {h.val_loss[h.best]:.1e}]"
        )
    for label, acc in rows.items():
        print(f"  {label:<34} " + " ".join(f"{a:>6.2f}" for a in acc))
    print(f"  (DTW-1NN over the whole test set: {dtw_time:.1f} s)")


def costs(lib: MovementLibrary, split: DemonstrationSplit, repeats: int) -> None:
    demo = max(split.test, key=lambda d: len(d.t))
    t, y, n = demo.t, demo.y, len(demo.t)
    est = PhaseEstimator().fit(split.train, lib)
    print(
        f"\ncost per observed sample, {lib.n_classes} classes, {lib.n_dims}-D, the longest test "
        f"recording ({n} samples) [us]"
    )
    print(f"  {'method':<10} {'batch':>8} {'stream':>8}   (targets: 50 batch, 100 stream)")
    for method in ("integral", "filter", "estimate"):
        e = est if method == "estimate" else None

        def batch(m: str = method, e: object = e) -> None:
            lib.recognize(t, y, m, e)  # type: ignore[arg-type]

        def stream(m: str = method, e: object = e) -> None:
            s = lib.stream(m, e)  # type: ignore[arg-type]
            for i in range(n):
                s.update(t[i], y[i])

        b = median_seconds(batch, repeats) / n * 1e6
        st = median_seconds(stream, max(repeats // 3, 3)) / n * 1e6
        print(f"  {method:<10} {b:>8.1f} {st:>8.1f}")
    half = n // 2
    refs = [d.y for d in split.train]

    def dtw_query() -> None:
        for ref in refs:
            dtw_ndim.distance_fast(y[:half], ref, psi=(0, 0, 0, len(ref)))

    dtw = median_seconds(dtw_query, repeats)
    print(
        f"\ncost of one query: the first {half} samples against every class "
        f"({len(refs)} training recordings for DTW) [ms]"
    )
    print(f"  {'DTW-1NN (dtaidistance)':<26} {dtw * 1e3:>8.2f}")
    for method in ("integral", "filter", "estimate"):
        e = est if method == "estimate" else None
        ours = median_seconds(
            lambda m=method, e=e: lib.recognize(t[:half], y[:half], m, e), repeats
        )
        print(f"  {method:<26} {ours * 1e3:>8.2f}   ratio to DTW-1NN {ours / dtw:.2f}")


def dtw_agreement(split: DemonstrationSplit) -> None:
    test_path = Path(__file__).parents[1] / "tests" / "recognition"
    sys.path.insert(0, str(test_path))
    from test_many_classes import open_end_dtw  # noqa: PLC0415

    refs = [d.y for d in split.train[:12]]
    worst = 0.0
    for demo in split.test[:3]:
        ours = np.sqrt(open_end_dtw(demo.y, refs))
        theirs = dtw_prefix_costs(demo.y, refs)
        worst = max(worst, float(np.max(np.abs(ours - theirs) / theirs)))
    print(
        f"\nnumpy open-end DTW of the tests against dtaidistance (3 queries x 12 references, "
        f"every prefix): largest relative difference {worst:.1e}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9, help="timing repeats (median)")
    args = parser.parse_args()
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"bench_many_classes: {NOISE_NOTE}")
    print(f"  load average {load} on {os.cpu_count()} cores at start")
    many = strokes(0)
    libs = {
        "defaults": MovementLibrary.fit({lb: many.by_label(lb) for lb in many.labels}),
        "15 basis, no shrinkage": MovementLibrary.fit(
            {lb: many.by_label(lb) for lb in many.labels}, **TEST_SETTINGS
        ),
    }
    accuracy_table("strokes(0)", many, libs)
    reach = reaching(0)
    accuracy_table(
        "reaching(0)",
        reach,
        {"defaults": MovementLibrary.fit({lb: reach.by_label(lb) for lb in reach.labels})},
    )
    costs(libs["15 basis, no shrinkage"], many, args.repeats)
    dtw_agreement(many)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"\nload average {load} at the end")


if __name__ == "__main__":
    main()
