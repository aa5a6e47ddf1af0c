"""Demonstrations as an NPZ archive (the ``.npz`` format of :mod:`phasemp.datasets.io`).

A NumPy archive that ``np.load(path, allow_pickle=False)`` reads: ``format_version`` (integer
scalar), ``t`` (the times of all demonstrations one after the other, shape (n_samples,), in
[s]), ``y`` (shape (n_samples, n_dims)), ``lengths`` (shape (n_demos,), the n_steps of each
demonstration), ``labels`` (fixed-width unicode, shape (n_demos,)) and, when every
demonstration has a phase, ``phase`` (shape (n_samples,)).

Internal API of :mod:`phasemp.datasets` (not re-exported): :func:`write_npz`, :func:`read_npz`;
:data:`FORMAT_VERSION` is public in :mod:`phasemp.datasets.io`.
"""

from __future__ import annotations

import tokenize
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from phasemp.datasets.flat_demonstrations import FlatDemonstrations
from phasemp.errors import ModelFormatError

__all__ = ["FORMAT_VERSION", "read_npz", "write_npz"]

FORMAT_VERSION = 1
"""Version of the NPZ layout this module writes and reads."""

_NPZ_ENTRIES = ("format_version", "t", "y", "lengths", "labels")
# What reading a damaged archive raises (numpy's header parser can raise tokenize's TokenError).
_READ_ERRORS: tuple[type[Exception], ...] = (zipfile.BadZipFile, zlib.error, EOFError, OSError)
_READ_ERRORS += (RuntimeError, ValueError, tokenize.TokenError)


def write_npz(path: Path, flat: FlatDemonstrations) -> None:
    """Write a flat set to a new NPZ archive at ``path`` (it must not exist yet)."""
    width = max(1, *(len(label) for label in flat.labels))
    optional: dict[str, Any] = {} if flat.phase is None else {"phase": flat.phase}
    with path.open("xb") as f:
        # The optional entry is not written last: a damaged central directory can silently lose
        # the last entry of an archive, and losing a required one is detected.
        np.savez(
            f,
            format_version=np.array(FORMAT_VERSION, dtype=np.int64),
            t=flat.t,
            y=flat.y,
            **optional,
            lengths=np.array(flat.lengths, dtype=np.int64),
            labels=np.array(flat.labels, dtype=f"<U{width}"),
        )


def read_npz(path: Path) -> tuple[FlatDemonstrations, list[int]]:
    """Read an NPZ archive of demonstrations, without unpickling.

    Returns:
        The flat set, and the id of each demonstration (its index, 0 to n_demos - 1).

    Raises:
        ModelFormatError: A damaged archive, another format version, or a missing or
            malformed entry.
    """
    arrays = _npz_arrays(path)
    version = arrays.get("format_version")
    if not isinstance(version, np.ndarray) or version.shape != () or version.dtype.kind not in "iu":
        got = "no such entry" if version is None else repr(np.asarray(version).tolist())
        raise ModelFormatError(f"expected an integer format_version, got {got}")
    if int(version) != FORMAT_VERSION:
        raise ModelFormatError(f"expected format_version {FORMAT_VERSION}, got {int(version)}")
    missing = [key for key in _NPZ_ENTRIES if key not in arrays]
    if missing:
        raise ModelFormatError(
            f"expected the entries {', '.join(_NPZ_ENTRIES)}, got no {', '.join(missing)}"
        )
    _check_entry("t", arrays["t"], "fiu", ("n_samples",))
    n = len(arrays["t"])
    _check_entry("y", arrays["y"], "fiu", (n, "n_dims"))
    _check_entry("lengths", arrays["lengths"], "iu", ("n_demos",))
    _check_entry("labels", arrays["labels"], "U", (len(arrays["lengths"]),))
    if "phase" in arrays:
        _check_entry("phase", arrays["phase"], "fiu", (n,))
    lengths = arrays["lengths"]
    if np.any(lengths < 0) or lengths.sum() != n:
        raise ModelFormatError(
            f"expected lengths >= 0 summing to {n} (the samples in t), got a sum of "
            f"{lengths.sum()} and a least length of {lengths.min(initial=0)}"
        )
    labels = [str(label) for label in arrays["labels"]]
    flat = FlatDemonstrations(
        arrays["t"], arrays["y"], lengths.tolist(), labels, arrays.get("phase")
    )
    return flat, list(range(len(labels)))


def _check_entry(key: str, array: object, kinds: str, shape: tuple[int | str, ...]) -> None:
    """Check that an entry has a dtype of ``kinds`` and ``shape`` (a str: any length there)."""
    kind = {"fiu": "real", "iu": "integer", "U": "unicode"}[kinds]
    wanted = f"({', '.join(map(str, shape))}{',' if len(shape) == 1 else ''})"
    if not isinstance(array, np.ndarray):
        raise ModelFormatError(f"expected {key} a {kind} .npy array, got {type(array).__name__}")
    if (
        array.dtype.kind not in kinds
        or array.ndim != len(shape)
        or any(isinstance(s, int) and s != d for s, d in zip(shape, array.shape, strict=True))
    ):
        raise ModelFormatError(
            f"expected {key} {kind}, of shape {wanted}, got dtype {array.dtype} and shape "
            f"{array.shape}"
        )


def _npz_arrays(path: Path) -> dict[str, Any]:
    """The entries of an npz archive that this format uses, read without unpickling."""
    with path.open("rb") as f:
        try:
            with zipfile.ZipFile(f) as archive:
                damaged = archive.testzip()  # every entry's CRC, before numpy parses any header
            if damaged is None:
                f.seek(0)
                with np.load(f, allow_pickle=False) as npz:
                    return {key: npz[key] for key in npz.files if key in (*_NPZ_ENTRIES, "phase")}
        except _READ_ERRORS as err:
            raise ModelFormatError(
                f"expected an intact npz archive, got a corrupted one ({type(err).__name__}: {err})"
            ) from err
    raise ModelFormatError(f"expected an intact npz archive, got a corrupted entry {damaged!r}")
