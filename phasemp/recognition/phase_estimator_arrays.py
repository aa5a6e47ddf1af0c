"""The arrays of a saved PhaseEstimator: its settings, input normalisation and network weights.

:meth:`PhaseEstimator.save <phasemp.recognition.phase_estimator.PhaseEstimator.save>` writes
them through :func:`phasemp.io.npz.write_npz` (kind ``"phasemp.PhaseEstimator"``) and
:meth:`~phasemp.recognition.phase_estimator.PhaseEstimator.load` reads them back. This module
knows the layout, not the class: :func:`encode` takes the settings and fitted values as
dictionaries, :func:`decode` checks a file's arrays and gives them back as such.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from phasemp.errors import ModelFormatError
from phasemp.io.npz import check_entry
from phasemp.recognition.mlp import MLP, TrainingHistory

__all__ = ["KIND", "decode", "encode"]

KIND = "phasemp.PhaseEstimator"
"""The ``kind`` entry of a phase-estimator file (version: ``phasemp.io.npz.FORMAT_VERSIONS``)."""


_COUNTS = ("window", "seed", "max_iter", "max_rows", "patience")


def encode(settings: Mapping[str, Any], fitted: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """The arrays of a fitted estimator.

    Args:
        settings: The constructor's arguments by name (``hidden``, ``activation``,
            ``validation_fraction``, ``weight_decay`` and the integers ``window``, ``seed``,
            ``max_iter``, ``max_rows``, ``patience``, ``augment``).
        fitted: The fitted attributes by name, with their trailing underscore.

    Returns:
        Entry name -> array, ready for :func:`phasemp.io.npz.write_npz`.
    """
    h: TrainingHistory = fitted["history_"]
    return {
        "hidden": np.array(settings["hidden"], dtype=np.int64),
        "activation": np.array(settings["activation"]),
        "settings": np.array([settings[name] for name in _COUNTS], np.int64),
        "validation_fraction": np.array(settings["validation_fraction"]),
        "weight_decay": np.array(float(settings["weight_decay"])),
        "augment": np.array(settings["augment"], np.int64),
        "n_dims": np.array(fitted["n_dims_"]),
        "input_mean": fitted["input_mean_"],
        "input_std": fitted["input_std_"],
        "weights": fitted["weights_"],
        "validation_demos": fitted["validation_demos_"],
        "history": np.array([h.loss, h.val_loss or [np.nan] * len(h.loss), h.mu]),
        "history_info": np.array([str(h.best), h.stop, str(h.rejected)]),
    }


def decode(a: Mapping[str, np.ndarray]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Settings and fitted values from the arrays of a file, checked.

    Args:
        a: Entries by name, as :func:`phasemp.io.npz.read_npz` returns them.

    Returns:
        The constructor's arguments by name, and the fitted attributes by name. A file without
        ``weight_decay`` and ``augment`` (written before they were saved) was trained without
        either: its defaults then were 0.

    Raises:
        ModelFormatError: A missing entry, or one of the wrong dtype, shape or value.
    """
    hidden = check_entry(a, "hidden", "integer", ("n_layers",))
    counts = check_entry(a, "settings", "integer", (len(_COUNTS),))
    settings: dict[str, Any] = dict(zip(_COUNTS, (int(v) for v in counts), strict=True))
    settings.update(
        hidden=[int(v) for v in hidden],
        activation=str(check_entry(a, "activation", "unicode", ())),
        validation_fraction=float(check_entry(a, "validation_fraction", "real", ())),
        weight_decay=float(check_entry(a, "weight_decay", "real", ()))
        if "weight_decay" in a
        else 0.0,
        augment=int(check_entry(a, "augment", "integer", ())) if "augment" in a else 0,
    )
    n_dims = int(check_entry(a, "n_dims", "integer", ()))
    n_inputs = 1 + settings["window"] * n_dims
    network = MLP((n_inputs, *settings["hidden"], 1), settings["activation"])
    mean = check_entry(a, "input_mean", "real", (n_inputs,), finite=True).astype(float)
    std = check_entry(a, "input_std", "real", (n_inputs,), finite=True).astype(float)
    weights = check_entry(a, "weights", "real", (network.n_weights,), finite=True)
    if not np.all(std > 0):
        raise ModelFormatError("expected positive input_std, got a value <= 0")
    loss, val_loss, mu = (
        list(map(float, row)) for row in check_entry(a, "history", "real", (3, "n"))
    )
    best, stop, rejected = (str(v) for v in check_entry(a, "history_info", "unicode", (3,)))
    fitted: dict[str, Any] = {
        "n_dims_": n_dims,
        "input_mean_": mean,
        "input_std_": std,
        "weights_": weights.astype(float),
        "history_": TrainingHistory(
            loss, [] if np.all(np.isnan(val_loss)) else val_loss, mu, int(best), stop, int(rejected)
        ),
        "validation_demos_": check_entry(a, "validation_demos", "integer", ("n_val",)).astype(
            np.int64
        ),
    }
    return settings, fitted
