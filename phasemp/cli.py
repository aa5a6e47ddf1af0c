"""Command line: ``python -m phasemp reproduce`` and ``python -m phasemp preview``."""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType

from phasemp.errors import PhasempError

__all__ = ["EXAMPLES", "main"]

#: The examples ``reproduce`` runs, in order: (file stem in examples/, what it reproduces).
EXAMPLES: tuple[tuple[str, str], ...] = (
    ("fig1_features_and_phase", "Fig. 1: features and phase"),
    ("fig2_parabolas", "Fig. 2: parabolas, samples, conditioning"),
    ("fig4_reaching_alignment", "Fig. 4: alignment of the reaching classes"),
    ("reaching_recognition", "Fig. 5: movement and phase recognition"),
    ("reaching_prediction", "Fig. 6c: prediction of a movement in progress"),
    ("reaching_perception", "Fig. 7 and 6d: the neural phase estimator"),
    ("panda_hook_covariance", "Fig. 9-10: 7-DoF covariance with and without alignment"),
    ("panda_constrained_timing", "Constrained timing on the Panda"),
)


def _examples_dir() -> Path:
    """The repository's examples/ folder (reproduce runs from a source checkout)."""
    return Path(__file__).resolve().parent.parent / "examples"


def _load_example(stem: str) -> ModuleType | None:
    path = _examples_dir() / f"{stem}.py"
    if not path.is_file():
        return None
    spec = importlib.util.spec_from_file_location(f"phasemp_example_{stem}", path)
    if spec is None or spec.loader is None:
        return None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def reproduce(out_dir: Path, only: Sequence[str] = ()) -> int:
    """Run the examples that reproduce the paper's figures and print what they measured.

    Args:
        out_dir: Folder for the figures.
        only: Stems of the examples to run (all when empty).

    Returns:
        The process exit code: 0 when every example ran, 1 otherwise.
    """
    if not _examples_dir().is_dir():
        print(f"reproduce needs the source checkout's examples/ folder ({_examples_dir()})")
        return 1
    known = [stem for stem, _ in EXAMPLES]
    unknown = [stem for stem in only if stem not in known]
    if unknown:
        print(f"unknown example {unknown[0]!r}; examples are: {', '.join(known)}")
        return 2
    failures = 0
    print(f"{'example / measured':<64} {'value':>14}")
    print("-" * 79)
    for stem, title in EXAMPLES:
        if only and stem not in only:
            continue
        module = _load_example(stem)
        if module is None:
            continue
        run: Callable[[Path], dict[str, float]] = module.run
        start = time.perf_counter()
        try:
            rows = run(out_dir)
        except Exception as err:  # noqa: BLE001 - report every example, then fail
            failures += 1
            print(f"{title}: FAILED with {type(err).__name__}: {err}")
            continue
        print(f"{title}  ({time.perf_counter() - start:.1f} s)")
        for name, value in rows.items():
            print(f"  {name:<62} {value:>14.6g}")
    print("-" * 79)
    print(f"figures written to {out_dir.resolve()}")
    return 1 if failures else 0


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m phasemp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="run the examples and print what they measure")
    rep.add_argument("--out", type=Path, default=Path("results"), help="folder for figures")
    rep.add_argument("--only", nargs="*", default=(), help="stems of the examples to run")
    try:
        from phasemp.preview_cli import add_preview_parser
    except ImportError:
        pass
    else:
        add_preview_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m phasemp``; returns the exit code."""
    args = _build_parser().parse_args(argv)
    if args.command == "reproduce":
        return reproduce(args.out, args.only)
    try:
        handler: Callable[[argparse.Namespace], int] = args.func
        return handler(args)
    except PhasempError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
