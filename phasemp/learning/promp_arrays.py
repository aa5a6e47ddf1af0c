"""The arrays of a saved ProMP: how its settings and fitted values are laid out in a file.

:meth:`ProMP.save <phasemp.learning.promp.ProMP.save>` writes these arrays through
:func:`phasemp.io.npz.write_npz` (kind ``"phasemp.ProMP"``), and :meth:`ProMP.load
<phasemp.learning.promp.ProMP.load>` reads them back through :func:`phasemp.io.npz.read_npz`.
This module knows the layout, not the class: :func:`encode` takes the settings and the fitted
values as dictionaries, :func:`decode` checks a file's arrays and gives them back as such. A
file whose values no fit could have produced (a covariance that is not positive semi-definite, a
noise that is not positive, a non-finite reference duration) is refused here, at load.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from phasemp.errors import ModelFormatError
from phasemp.io.npz import check_entry
from phasemp.learning.alignment_result import AlignmentResult
from phasemp.learning.covariance import checked_covariance
from phasemp.learning.phase import BetaPhase
from phasemp.learning.phase_distribution import PhaseDistribution
from phasemp.learning.selection import Candidate, Selection

__all__ = ["KIND", "decode", "encode"]

KIND = "phasemp.ProMP"
"""The ``kind`` entry of a ProMP file (its version: :data:`phasemp.io.npz.FORMAT_VERSIONS`)."""

_SETTINGS = (
    "n_basis",
    "width",
    "fit_weight",
    "ridge",
    "min_duration",
    "max_iter",
    "min_phase_std",
    "ignore_offsets",
)
_REQUIRED: tuple[str, ...] = ("settings", "setting_shape", "setting_alignment")
_REQUIRED += ("setting_shrinkage", "n_dims", "aligned", "t_ref", "shape_", "shrinkage", "basis")
_REQUIRED += ("profiles", "alignment", "weights", "residuals", "mean_w", "cov_w", "cov_y")
_REQUIRED += ("reference_timing", "pd_t_grid", "pd_mean", "pd_std", "has_alignment_result")
_REQUIRED += ("has_selection",)
_RESULT: tuple[str, ...] = (
    "ar_scalars",
    "ar_residuals",
    "ar_classic_residuals",
    "ar_kept_classic",
    "ar_history",
)
_RESULT += ("ar_reasons",)
_SELECTION: tuple[str, ...] = (
    "sel_scalars",
    "sel_labels",
    "sel_n_basis",
    "sel_shapes",
    "sel_kept",
    "sel_n_alpha",
)
_SELECTION += ("sel_shrinkages", "sel_log_likelihoods", "sel_held_out", "sel_held_out_fitted")
_SELECTION += ("sel_held_out_window", "sel_profiles")
_HELD_OUT = ("held_out", "held_out_fitted", "held_out_window")


def encode(settings: Mapping[str, Any], fitted: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """The arrays of a fitted ProMP.

    Args:
        settings: The constructor's arguments by name (``n_basis``, ``width``, ``shape``,
            ``alignment``, ``fit_weight``, ``ridge``, ``min_duration``, ``ignore_offsets``,
            ``max_iter``, ``min_phase_std``, ``shrinkage``).
        fitted: The fitted attributes by name, with their trailing underscore, and ``basis``.

    Returns:
        Entry name -> array, ready for :func:`phasemp.io.npz.write_npz`.
    """
    shape = settings["shape"]
    shrinkage = settings["shrinkage"]
    values = {
        **settings,
        "n_basis": np.nan if settings["n_basis"] == "auto" else settings["n_basis"],
    }
    basis = fitted["basis"]
    out: dict[str, np.ndarray] = {
        "settings": np.array([values[name] for name in _SETTINGS], dtype=float),
        "setting_shape": np.array([np.nan, np.nan] if isinstance(shape, str) else list(shape)),
        "setting_alignment": np.array(settings["alignment"]),
        "setting_shrinkage": np.array(
            shrinkage if isinstance(shrinkage, str) else repr(float(shrinkage))
        ),
        "n_dims": np.array(fitted["n_dims_"]),
        "aligned": np.array(fitted["aligned_"]),
        "t_ref": np.array(fitted["t_ref_"]),
        "shape_": np.array(fitted["shape_"], dtype=float),
        "shrinkage": np.array(fitted["shrinkage_"]),
        "basis": np.array([basis.n_basis, basis.width], dtype=float),
        "profiles": np.array([p.to_array() for p in fitted["profiles_"]]),
        "alignment": fitted["alignment_"],
        "weights": fitted["weights_"],
        "residuals": fitted["residuals_"],
        "mean_w": fitted["mean_w_"],
        "cov_w": fitted["cov_w_"],
        "cov_y": fitted["cov_y_"],
        "reference_timing": fitted["reference_timing_"].to_array(),
    }
    pd = fitted["phase_distribution_"].to_arrays()
    out.update({"pd_t_grid": pd["t_grid"], "pd_mean": pd["mean"], "pd_std": pd["std"]})
    ar: AlignmentResult | None = fitted["alignment_result_"]
    out["has_alignment_result"] = np.array(ar is not None)
    if ar is not None:
        out["ar_scalars"] = np.array([ar.t_ref, ar.cost, ar.classic_cost, ar.n_iter, *ar.shape])
        out["ar_residuals"] = ar.residuals
        out["ar_classic_residuals"] = ar.classic_residuals
        out["ar_kept_classic"] = ar.kept_classic
        out["ar_history"] = ar.history
        out["ar_reasons"] = np.array(ar.reasons, dtype=str)
    selection: Selection | None = fitted["selection_"]
    out["has_selection"] = np.array(selection is not None)
    if selection is not None:
        out.update(_encode_selection(selection))
    return out


def _encode_selection(selection: Selection) -> dict[str, np.ndarray]:
    """The arrays of a selection: one row per candidate, intensities padded with nan."""
    cands = selection.candidates
    n_alpha = np.array([len(c.shrinkages) for c in cands])

    def padded(name: str) -> np.ndarray:
        out = np.full((len(cands), int(n_alpha.max())), np.nan)
        for row, c in zip(out, cands, strict=True):
            row[: len(getattr(c, name))] = getattr(c, name)
        return out

    return {
        "sel_scalars": np.array([selection.chosen, selection.n_folds]),
        "sel_labels": np.array([c.label for c in cands], dtype=str),
        "sel_n_basis": np.array([c.n_basis for c in cands]),
        "sel_shapes": np.array([c.shape for c in cands], dtype=float),
        "sel_kept": np.array([c.kept_classic for c in cands]),
        "sel_profiles": np.array([[p.to_array() for p in c.profiles] for c in cands]),
        "sel_n_alpha": n_alpha,
        "sel_shrinkages": padded("shrinkages"),
        "sel_log_likelihoods": padded("log_likelihoods"),
        **{f"sel_{k}": np.array([getattr(c, k) for c in cands]) for k in _HELD_OUT},
    }


def decode(a: Mapping[str, np.ndarray]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Settings and fitted values from the arrays of a file, checked.

    Args:
        a: Entries by name, as :func:`phasemp.io.npz.read_npz` returns them.

    Returns:
        The constructor's arguments by name, and the fitted attributes by name (with
        ``basis``: the fitted basis as (n_basis, width)).

    Raises:
        ModelFormatError: A missing entry, one of the wrong dtype or shape, or values no fit
            produces (non-finite numbers, a covariance that is not positive semi-definite, a
            noise covariance that is not positive definite).
    """
    _require(a, _REQUIRED)
    values = check_entry(a, "settings", "real", (len(_SETTINGS),))
    if not np.all(np.isfinite(values[1:])):
        raise ModelFormatError("expected finite settings, got NaN or inf")
    raw = dict(zip(_SETTINGS, values.tolist(), strict=True))
    shape_setting = check_entry(a, "setting_shape", "real", (2,))
    settings: dict[str, Any] = {
        "n_basis": "auto" if np.isnan(raw["n_basis"]) else int(raw["n_basis"]),
        "width": raw["width"],
        "shape": (
            "auto"
            if np.isnan(shape_setting).any()
            else (float(shape_setting[0]), float(shape_setting[1]))
        ),
        "alignment": str(check_entry(a, "setting_alignment", "unicode", ())),
        "fit_weight": raw["fit_weight"],
        "ridge": raw["ridge"],
        "min_duration": raw["min_duration"],
        "ignore_offsets": bool(raw["ignore_offsets"]),
        "shrinkage": _shrinkage_setting(str(check_entry(a, "setting_shrinkage", "unicode", ()))),
        "max_iter": None if int(raw["max_iter"]) == -1 else int(raw["max_iter"]),
        "min_phase_std": raw["min_phase_std"],
    }
    basis = check_entry(a, "basis", "real", (2,), finite=True)
    n_dims = int(check_entry(a, "n_dims", "integer", ()))
    n_w = n_dims * int(basis[0])
    n_demos = a["profiles"].shape[0] if a["profiles"].ndim == 2 else -1
    for key, shape in {
        "profiles": (n_demos, 5),
        "alignment": (n_demos, 2),
        "weights": (n_demos, n_w),
        "residuals": (n_demos,),
        "mean_w": (n_w,),
        "reference_timing": (5,),
    }.items():
        check_entry(a, key, "real", shape, finite=True)
    cov_w = checked_covariance(a["cov_w"], (n_w, n_w), "cov_w", ModelFormatError)
    cov_y = checked_covariance(a["cov_y"], (n_dims, n_dims), "cov_y", ModelFormatError)
    if not np.linalg.eigvalsh(cov_y)[0] > 0:
        raise ModelFormatError("expected a positive definite cov_y, got a singular one")
    t_ref = float(check_entry(a, "t_ref", "real", (), finite=True))
    if not t_ref > 0:
        raise ModelFormatError(f"expected t_ref > 0, got {t_ref}")
    n_grid = a["pd_t_grid"].shape[0] if a["pd_t_grid"].ndim == 1 else -1
    for key in ("pd_t_grid", "pd_mean", "pd_std"):
        check_entry(a, key, "real", (n_grid,), finite=True)
    shape_fitted = check_entry(a, "shape_", "real", (2,), finite=True)
    fitted: dict[str, Any] = {
        "basis": (int(basis[0]), float(basis[1])),
        "n_dims_": n_dims,
        "aligned_": bool(a["aligned"]),
        "profiles_": tuple(BetaPhase.from_array(row) for row in a["profiles"]),
        "alignment_": a["alignment"],
        "t_ref_": t_ref,
        "shape_": (float(shape_fitted[0]), float(shape_fitted[1])),
        "reference_timing_": BetaPhase.from_array(a["reference_timing"]),
        "weights_": a["weights"],
        "residuals_": a["residuals"],
        "mean_w_": a["mean_w"],
        "cov_w_": cov_w,
        "shrinkage_": float(check_entry(a, "shrinkage", "real", (), finite=True)),
        "cov_y_": cov_y,
        "phase_distribution_": PhaseDistribution(a["pd_t_grid"], a["pd_mean"], a["pd_std"]),
        "selection_": _decode_selection(a, n_demos) if bool(a["has_selection"]) else None,
        "alignment_result_": None,
    }
    if bool(a["has_alignment_result"]):
        fitted["alignment_result_"] = _decode_result(a, fitted, n_demos)
    return settings, fitted


def _decode_result(
    a: Mapping[str, np.ndarray], fitted: Mapping[str, Any], n_demos: int
) -> AlignmentResult:
    _require(a, _RESULT)
    if fitted["selection_"] is None:
        raise ModelFormatError("expected the selection of an aligned model, it is missing")
    t_ref, cost, classic_cost, n_iter, sa, sb = check_entry(a, "ar_scalars", "real", (6,))
    return AlignmentResult(
        profiles=fitted["profiles_"],
        shape=(float(sa), float(sb)),
        t_ref=float(t_ref),
        cost=float(cost),
        classic_cost=float(classic_cost),
        residuals=check_entry(a, "ar_residuals", "real", (n_demos,)),
        classic_residuals=check_entry(a, "ar_classic_residuals", "real", (n_demos,)),
        kept_classic=check_entry(a, "ar_kept_classic", "bool", (n_demos,)),
        reasons=tuple(str(r) for r in check_entry(a, "ar_reasons", "unicode", (n_demos,))),
        selection=fitted["selection_"],
        n_iter=int(n_iter),
        history=check_entry(a, "ar_history", "real", ("n_history",)),
    )


def _decode_selection(a: Mapping[str, np.ndarray], n_demos: int) -> Selection:
    _require(a, _SELECTION)
    labels = check_entry(a, "sel_labels", "unicode", ("n_candidates",))
    n = len(labels)
    n_alpha = check_entry(a, "sel_n_alpha", "integer", (n,))
    width = a["sel_shrinkages"].shape[-1]
    chosen, n_folds = (int(v) for v in check_entry(a, "sel_scalars", "integer", (2,)))
    if not 0 <= chosen < n or np.any((n_alpha < 1) | (n_alpha > width)):
        raise ModelFormatError(f"expected a chosen candidate within 0..{n - 1}, got {chosen}")
    n_basis = check_entry(a, "sel_n_basis", "integer", (n,))
    shapes = check_entry(a, "sel_shapes", "real", (n, 2))
    kept = check_entry(a, "sel_kept", "bool", (n, n_demos))
    profiles = check_entry(a, "sel_profiles", "real", (n, n_demos, 5), finite=True)
    alphas = check_entry(a, "sel_shrinkages", "real", (n, width))
    values = check_entry(a, "sel_log_likelihoods", "real", (n, width))
    held = {k: check_entry(a, f"sel_{k}", "real", (n, n_demos)) for k in _HELD_OUT}
    candidates = tuple(
        Candidate(
            label=str(labels[i]),
            profiles=tuple(BetaPhase.from_array(row) for row in profiles[i]),
            n_basis=int(n_basis[i]),
            shape=(float(shapes[i, 0]), float(shapes[i, 1])),
            kept_classic=kept[i],
            shrinkages=alphas[i, : n_alpha[i]],
            log_likelihoods=values[i, : n_alpha[i]],
            **{k: v[i] for k, v in held.items()},
        )
        for i in range(n)
    )
    return Selection(candidates, chosen, n_folds)


def _require(a: Mapping[str, np.ndarray], keys: tuple[str, ...]) -> None:
    missing = [k for k in keys if k not in a]
    if missing:
        raise ModelFormatError(f"expected the entries {', '.join(missing)}, they are missing")


def _shrinkage_setting(text: str) -> str | float:
    if text in ("auto", "ledoit-wolf"):
        return text
    try:
        return float(text)
    except ValueError:
        raise ModelFormatError(
            f"expected the shrinkage setting 'auto', 'ledoit-wolf' or a number, got {text!r}"
        ) from None
