"""Reading and writing PhaseEstimators as ``.npz`` files, without pickle, with a format version."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from phasemp.errors import ModelFormatError
from phasemp.learning.mlp import TrainingHistory
from phasemp.learning.npz_files import load_npz_model

if TYPE_CHECKING:
    from phasemp.learning.phase_estimator import PhaseEstimator

__all__ = ["FORMAT_VERSION", "load_phase_estimator", "save_phase_estimator"]

#: Version of the file layout written by :func:`save_phase_estimator`; others are refused.
FORMAT_VERSION = 1
_KIND = "phasemp.PhaseEstimator"
_ARRAYS = (
    "format_version", "kind", "hidden", "activation", "settings", "validation_fraction",
    "n_dims", "input_mean", "input_std", "weights", "validation_demos", "history",
    "history_info",
)  # fmt: skip


def save_phase_estimator(estimator: PhaseEstimator, path: str | Path) -> None:
    """Write a fitted estimator to ``path`` (``.npz``).

    Raises:
        NotFittedError: The estimator is not fitted.
    """
    estimator._check_fitted()
    e, h = estimator, estimator.history_
    out = {
        "format_version": np.array(FORMAT_VERSION),
        "kind": np.array(_KIND),
        "hidden": np.array(e.hidden, dtype=np.int64),
        "activation": np.array(e.activation),
        "settings": np.array([e.window, e.seed, e.max_iter, e.max_rows, e.patience], np.int64),
        "validation_fraction": np.array(e.validation_fraction),
        "n_dims": np.array(e.n_dims_),
        "input_mean": e.input_mean_,
        "input_std": e.input_std_,
        "weights": e.weights_,
        "validation_demos": e.validation_demos_,
        "history": np.array([h.loss, h.val_loss or [np.nan] * len(h.loss), h.mu]),
        "history_info": np.array([str(h.best), h.stop, str(h.rejected)]),
    }
    with open(path, "wb") as fh:
        np.savez(fh, **out)


def load_phase_estimator(path: str | Path) -> PhaseEstimator:
    """Read an estimator written by :func:`save_phase_estimator`.

    Raises:
        ModelFormatError: The file is missing, corrupted, incomplete, of another kind or of
            another format version.
    """
    return load_npz_model(path, "PhaseEstimator", _from_arrays)


def _from_arrays(a: dict[str, np.ndarray]) -> PhaseEstimator:
    from phasemp.learning.phase_estimator import PhaseEstimator

    kind = str(a.get("kind", "unknown"))
    if kind != _KIND:
        raise ModelFormatError(f"expected a file of kind {_KIND!r}, got {kind!r}")
    version = int(a.get("format_version", -1))
    if version != FORMAT_VERSION:
        raise ModelFormatError(
            f"expected PhaseEstimator format version {FORMAT_VERSION}, got version {version}"
        )
    missing = [key for key in _ARRAYS if key not in a]
    if missing:
        raise ModelFormatError(f"expected a PhaseEstimator file, missing: {', '.join(missing)}")
    window, seed, max_iter, max_rows, patience = (int(v) for v in a["settings"])
    new = PhaseEstimator(
        [int(h) for h in a["hidden"]], window, str(a["activation"]), seed, max_iter,
        float(a["validation_fraction"]), max_rows, patience,
    )  # fmt: skip
    new.n_dims_ = int(a["n_dims"])
    n_inputs = 1 + window * new.n_dims_
    new.input_mean_, new.input_std_ = a["input_mean"].astype(float), a["input_std"].astype(float)
    new.weights_ = a["weights"].astype(float)
    if new.input_mean_.shape != (n_inputs,) or new.input_std_.shape != (n_inputs,):
        raise ModelFormatError(f"expected input normalisation of shape ({n_inputs},)")
    n_weights = new.network.n_weights
    if new.weights_.shape != (n_weights,) or not np.isfinite(new.weights_).all():
        raise ModelFormatError(
            f"expected {n_weights} finite weights, got shape {new.weights_.shape}"
        )
    loss, val_loss, mu = (list(map(float, row)) for row in a["history"])
    best, stop, rejected = (str(v) for v in a["history_info"])
    val_loss = [] if np.all(np.isnan(val_loss)) else val_loss
    new.history_ = TrainingHistory(loss, val_loss, mu, int(best), stop, int(rejected))
    new.validation_demos_ = a["validation_demos"].astype(np.int64)
    return new
