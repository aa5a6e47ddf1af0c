"""Fit time of aligned ProMPs (alignment and every held-out choice) against the classic fit.

Targets (issue 12): a 7-DoF set of 34 demonstrations x 45 samples that neither start nor end at
rest, at most 1 s (2.4-3.2 s before); the reaching training set (100 demonstrations, 4
classes) at most 0.3 s; 100, 300 and 1000 demonstrations of one class growing linearly (the
time per demonstration is printed), 1000 at most 5 s. Each is timed in alternation with the
classic fit of the same data (``align=False``, which still chooses its shrinkage by the
held-out criterion) in the same run. The classic fit shares the criterion and the final
moments with the aligned one, so work that speeds up both leaves their ratio where it was:
read the ratio beside the absolute times.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import NOISE_NOTE, interleaved_ratio  # noqa: E402

sys.path.insert(0, str(Path(__file__).parents[1] / "tests" / "learning"))
from conftest import arm_cut  # noqa: E402

from phasemp.datasets import reaching  # noqa: E402
from phasemp.demonstration import Demonstration  # noqa: E402
from phasemp.learning import ProMP  # noqa: E402


def arm_recordings(seed: int = 0, n_demos: int = 34, n_dims: int = 7) -> list[Demonstration]:
    """Joint-space recordings cut out of a longer movement: never at rest at either end.

    The tests' set of this kind (tests/learning/conftest.py, ``arm_cut``): 40-50 samples at
    100 Hz each, starting 5-25 % into a movement of 0.6-0.9 s, 0.03 rad of spatial variability
    and 1 mrad of noise.
    """
    return arm_cut(np.random.default_rng(seed), n_demos, n_dims)


def _row(label: str, classes: list[list[Demonstration]], target: str, **settings: object) -> None:
    def fit(align: bool) -> None:
        for demos in classes:
            ProMP(**settings).fit(demos, align=align)  # type: ignore[arg-type]

    n_demos = sum(len(c) for c in classes)
    repeats = 5 if n_demos < 500 else 3
    aligned, classic, ratio = interleaved_ratio(lambda: fit(True), lambda: fit(False), repeats)
    print(
        f"{label:<44} aligned {aligned:7.3f} s ({aligned / n_demos * 1e3:5.2f} ms per demo)   "
        f"classic {classic:7.3f} s   ratio {ratio:5.1f}   {target}"
    )


def main() -> None:
    warnings.simplefilter("ignore")  # the warnings say which sets keep classic profiles
    print(f"# bench_alignment: {NOISE_NOTE}")
    arm = arm_recordings()
    _row("7-DoF, 34 demos x 45 samples", [arm], "(target <= 1 s)")
    _row("7-DoF, 34 demos x 45 samples, shape='auto'", [arm], "(7-8 s before)", shape="auto")
    data = reaching(seed=0)
    _row("reaching, 100 demos in 4 classes", [data.by_label(c) for c in data.labels], "(<= 0.3 s)")
    big = reaching(seed=1, n_train_per_class=1000, n_test_per_class=0).by_label("mov1")
    for n in (100, 300, 1000):
        _row(f"reaching mov1, {n} demos", [big[:n]], "(1000: <= 5 s)")
    model = ProMP().fit(arm)
    result = model.alignment_result_
    print(
        f"7-DoF: {result.n_iter} iterations, chosen {model.selection_.best.label!r}, "
        f"shrinkage {model.shrinkage_:g}"
    )


if __name__ == "__main__":
    main()
