"""Fit time of phase-aligned ProMPs on the reaching training set (100 demos, 4 classes).

Target (issue 12): at most 0.3 s for the whole training set with alignment and every choice
the held-out criterion makes. The classic ProMP (align=False, which still chooses its
shrinkage) is timed in alternation with it, movement_primitives 0.9.1's ``ProMP.imitate`` (no
alignment, no shrinkage) after them, in the same run, for reference: the classic fit shares
the criterion and the final moments with the aligned one, so the peer is the reference that
work on those does not move. The trace ratios are printed as fitted and without
shrinkage: the classic ProMP is shrunk further, towards a target whose weight-space trace is
larger, so the first ratio is smaller than the second.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import NOISE_NOTE, interleaved_ratio, median_seconds  # noqa: E402

from phasemp.datasets import reaching  # noqa: E402
from phasemp.learning import ProMP  # noqa: E402


def main() -> None:
    data = reaching(seed=0)
    classes = [data.by_label(label) for label in data.labels]
    n_demos = sum(len(c) for c in classes)

    def fit(align: bool) -> None:
        for demos in classes:
            ProMP().fit(demos, align=align)

    warnings.simplefilter("ignore")
    aligned, classic, ratio = interleaved_ratio(lambda: fit(True), lambda: fit(False), 9)
    print(f"# bench_fit: {NOISE_NOTE}")
    print(
        f"fit with alignment, {n_demos} demos in {len(classes)} classes: {aligned * 1e3:8.1f} ms"
        f"   (target <= 300 ms)"
    )
    print(f"fit without alignment (classic ProMP):            {classic * 1e3:8.1f} ms")
    print(f"ratio aligned / classic (timed in alternation):   {ratio:8.2f}")
    try:
        from movement_primitives.promp import ProMP as PeerProMP
    except ImportError:
        print("movement_primitives not installed (pip install -e '.[bench]'): peer skipped")
        return

    def peer_fit() -> None:
        for demos in classes:
            n_steps = min(d.n_steps for d in demos)
            T = np.array([d.t[:n_steps] / d.t[n_steps - 1] for d in demos])
            Y = np.array([d.y[:n_steps] for d in demos])
            PeerProMP(n_dims=2, n_weights_per_dim=9).imitate(T, Y)

    peer = median_seconds(peer_fit, repeats=7)
    print(f"movement_primitives 0.9.1 imitate (no alignment): {peer * 1e3:8.1f} ms")
    print(
        f"ratio aligned / peer classic: {aligned / peer:6.2f}   "
        f"classic / peer: {classic / peer:6.2f}"
    )
    for demos, label in zip(classes, data.labels, strict=True):
        a = ProMP().fit(demos, align=True)
        c = ProMP().fit(demos, align=False)
        a0 = ProMP(shrinkage=0.0).fit(demos, align=True)
        c0 = ProMP(shrinkage=0.0).fit(demos, align=False)
        print(
            f"  {label}: trace cov_w aligned / classic = "
            f"{np.trace(a.cov_w_) / np.trace(c.cov_w_):.3f} (shrinkage {a.shrinkage_:g} and "
            f"{c.shrinkage_:g}); without shrinkage {np.trace(a0.cov_w_) / np.trace(c0.cov_w_):.3f}"
        )


if __name__ == "__main__":
    main()
