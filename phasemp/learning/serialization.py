"""Reading and writing ProMPs as ``.npz`` files, without pickle, with a format version."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from phasemp.errors import ModelFormatError
from phasemp.learning.alignment import AlignmentResult
from phasemp.learning.npz_files import load_npz_model
from phasemp.learning.phase import BetaPhase
from phasemp.learning.phase_distribution import PhaseDistribution

if TYPE_CHECKING:
    from phasemp.learning.promp import ProMP

__all__ = ["FORMAT_VERSION", "load_promp", "save_promp"]

#: Version of the file layout written by :func:`save_promp`; other versions are refused.
FORMAT_VERSION = 1
_KIND = "phasemp.ProMP"
_ARRAYS = (
    "profiles",
    "alignment",
    "weights",
    "residuals",
    "mean_w",
    "cov_w",
    "cov_y",
    "reference_timing",
    "pd_t_grid",
    "pd_mean",
    "pd_std",
)
_RESULT_ARRAYS = ("ar_residuals", "ar_classic_residuals", "ar_kept_classic", "ar_history")


def save_promp(model: ProMP, path: str | Path) -> None:
    """Write a fitted ProMP to ``path`` (``.npz``).

    Raises:
        NotFittedError: The model is not fitted.
    """
    model._check_fitted()
    shape_auto = isinstance(model.shape, str)
    settings = np.array(
        [
            model.basis.n_basis,
            model.basis.width,
            model.fit_weight,
            model.ridge,
            model.min_duration,
            model.max_iter,
            model.min_phase_std,
            model.ignore_offsets,
        ],
        dtype=float,
    )
    shrinkage = (
        model.shrinkage if isinstance(model.shrinkage, str) else repr(float(model.shrinkage))
    )
    out: dict[str, np.ndarray] = {
        "format_version": np.array(FORMAT_VERSION),
        "kind": np.array(_KIND),
        "settings": settings,
        "setting_shape": np.array([np.nan, np.nan] if shape_auto else list(model.shape)),
        "setting_alignment": np.array(model.alignment),
        "setting_shrinkage": np.array(shrinkage),
        "n_dims": np.array(model.n_dims_),
        "aligned": np.array(model.aligned_),
        "t_ref": np.array(model.t_ref_),
        "shape_": np.array(model.shape_, dtype=float),
        "shrinkage": np.array(model.shrinkage_),
        "profiles": np.array([p.to_array() for p in model.profiles_]),
        "alignment": model.alignment_,
        "weights": model.weights_,
        "residuals": model.residuals_,
        "mean_w": model.mean_w_,
        "cov_w": model.cov_w_,
        "cov_y": model.cov_y_,
        "reference_timing": model.reference_timing_.to_array(),
    }
    pd = model.phase_distribution_.to_arrays()
    out.update({"pd_t_grid": pd["t_grid"], "pd_mean": pd["mean"], "pd_std": pd["std"]})
    ar = model.alignment_result_
    out["has_alignment_result"] = np.array(ar is not None)
    if ar is not None:
        out["ar_scalars"] = np.array([ar.t_ref, ar.cost, ar.classic_cost, ar.n_iter, *ar.shape])
        out["ar_residuals"] = ar.residuals
        out["ar_classic_residuals"] = ar.classic_residuals
        out["ar_kept_classic"] = ar.kept_classic
        out["ar_history"] = ar.history
    with open(path, "wb") as fh:
        np.savez(fh, **out)  # type: ignore[arg-type]


def load_promp(path: str | Path) -> ProMP:
    """Read a ProMP written by :func:`save_promp`.

    Raises:
        ModelFormatError: The file is missing, corrupted, incomplete, of another kind or of
            another format version.
    """
    return load_npz_model(path, "ProMP", _from_arrays)


def _from_arrays(a: dict[str, np.ndarray]) -> ProMP:
    from phasemp.learning.promp import ProMP

    version = a.get("format_version")
    if version is None or str(a.get("kind", "")) != _KIND:
        raise ModelFormatError("expected a phasemp ProMP file, got an .npz without its header")
    if int(version) != FORMAT_VERSION:
        raise ModelFormatError(
            f"expected format version {FORMAT_VERSION}, got version {int(version)}"
        )
    missing = [k for k in _ARRAYS if k not in a]
    if missing:
        raise ModelFormatError(f"expected arrays {missing} in the file, they are missing")
    n_basis, width, fit_weight, ridge, min_duration, max_iter, min_std, offsets = a["settings"]
    shape_setting = a["setting_shape"]
    shape: tuple[float, float] | str = (
        "auto"
        if np.isnan(shape_setting).any()
        else (float(shape_setting[0]), float(shape_setting[1]))
    )
    model = ProMP(
        int(n_basis),
        float(width),
        shape=shape,
        alignment=str(a["setting_alignment"]),
        fit_weight=float(fit_weight),
        ridge=float(ridge),
        min_duration=float(min_duration),
        ignore_offsets=bool(offsets),
        shrinkage=_shrinkage_setting(str(a["setting_shrinkage"])),
        max_iter=int(max_iter),
        min_phase_std=float(min_std),
    )
    n_dims = int(a["n_dims"])
    n_w = n_dims * int(n_basis)
    n_demos = a["profiles"].shape[0]
    expected = {
        "profiles": (n_demos, 5),
        "alignment": (n_demos, 2),
        "weights": (n_demos, n_w),
        "residuals": (n_demos,),
        "mean_w": (n_w,),
        "cov_w": (n_w, n_w),
        "cov_y": (n_dims, n_dims),
        "reference_timing": (5,),
    }
    for key, shp in expected.items():
        if a[key].shape != shp:
            raise ModelFormatError(f"expected {key} of shape {shp}, got {a[key].shape}")
    if not all(np.all(np.isfinite(a[k])) for k in _ARRAYS):
        raise ModelFormatError("expected finite arrays, the file holds NaN or inf")
    model.n_dims_ = n_dims
    model.aligned_ = bool(a["aligned"])
    model.profiles_ = tuple(BetaPhase.from_array(row) for row in a["profiles"])
    model.alignment_ = a["alignment"]
    model.t_ref_ = float(a["t_ref"])
    model.shape_ = (float(a["shape_"][0]), float(a["shape_"][1]))
    model.reference_timing_ = BetaPhase.from_array(a["reference_timing"])
    model.weights_ = a["weights"]
    model.residuals_ = a["residuals"]
    model.mean_w_ = a["mean_w"]
    model.cov_w_ = a["cov_w"]
    model.shrinkage_ = float(a["shrinkage"])
    model.cov_y_ = a["cov_y"]
    model.phase_distribution_ = PhaseDistribution(a["pd_t_grid"], a["pd_mean"], a["pd_std"])
    model.alignment_result_ = None
    if bool(a["has_alignment_result"]):
        missing = [k for k in (*_RESULT_ARRAYS, "ar_scalars") if k not in a]
        if missing:
            raise ModelFormatError(f"expected arrays {missing} in the file, they are missing")
        t_ref, cost, classic_cost, n_iter, sa, sb = a["ar_scalars"]
        model.alignment_result_ = AlignmentResult(
            profiles=model.profiles_,
            shape=(float(sa), float(sb)),
            t_ref=float(t_ref),
            cost=float(cost),
            classic_cost=float(classic_cost),
            residuals=a["ar_residuals"],
            classic_residuals=a["ar_classic_residuals"],
            kept_classic=a["ar_kept_classic"].astype(bool),
            n_iter=int(n_iter),
            history=a["ar_history"],
        )
    return model


def _shrinkage_setting(text: str) -> str | float:
    return text if text in ("auto", "ledoit-wolf") else float(text)
