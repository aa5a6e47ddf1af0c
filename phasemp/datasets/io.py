"""Reading and writing sets of demonstrations as CSV or NPZ files.

The format follows the file's suffix:

``.csv``
    A header line, then one row per sample (long format) with the columns
    ``demo,label,t,y0,y1,...,y{n_dims-1}`` and, when every demonstration has a phase, ``phase``.
    ``demo`` is an integer id that groups the rows of one demonstration; demonstrations are read in
    the order their ids first appear, and the columns may come in any order. Numbers are written
    with 17 significant digits, so reading gives back exactly the numbers written.
``.npz``
    A NumPy archive that ``np.load(path, allow_pickle=False)`` reads: ``format_version`` (integer
    scalar), ``t`` (the times of all demonstrations one after the other, shape (n_samples,), in
    [s]), ``y`` (shape (n_samples, n_dims)), ``lengths`` (shape (n_demos,), the n_steps of each
    demonstration), ``labels`` (fixed-width unicode, shape (n_demos,)) and, when every
    demonstration has a phase, ``phase`` (shape (n_samples,)).

Writing is atomic: the file appears complete or not at all, and an old file stays intact when
writing fails. Reading validates everything before returning anything.
"""

from __future__ import annotations

import csv
import math
import os
import re
import tokenize
import uuid
import zipfile
import zlib
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from phasemp.datasets.demonstration import Demonstration, validate_demonstrations
from phasemp.errors import InvalidDemonstrationError, ModelFormatError

__all__ = ["FORMAT_VERSION", "load_demonstrations", "save_demonstrations"]

FORMAT_VERSION = 1
"""Version of the NPZ layout this module writes and reads."""

_SUFFIXES = (".csv", ".npz")
_NPZ_ENTRIES = ("format_version", "t", "y", "lengths", "labels")
_Y_COLUMN = re.compile(r"y(0|[1-9][0-9]*)")
_CSV_COLUMNS = "demo,label,t,y0,y1,...[,phase]"
# What reading a damaged archive raises (numpy's header parser can raise tokenize's TokenError).
_READ_ERRORS: tuple[type[Exception], ...] = (zipfile.BadZipFile, zlib.error, EOFError, OSError)
_READ_ERRORS += (RuntimeError, ValueError, tokenize.TokenError)


class _Flat(NamedTuple):
    """A set of demonstrations laid end to end, as both formats store it."""

    t: np.ndarray  # (n_samples,) [s]
    y: np.ndarray  # (n_samples, n_dims)
    lengths: list[int]  # n_steps of each demonstration
    labels: list[str]
    phase: np.ndarray | None  # (n_samples,), or None when some demonstration has no phase


def save_demonstrations(path: str | os.PathLike[str], demos: Sequence[object]) -> None:
    """Write demonstrations to a CSV or NPZ file, the format chosen by the suffix of ``path``.

    Phases are written only when every demonstration has one.

    Args:
        path: Destination ending in ``.csv`` or ``.npz``; an existing file is replaced.
        demos: At least one :class:`Demonstration` (or pair ``(t, y)``), all of the same n_dims.

    Raises:
        ModelFormatError: The suffix is neither ``.csv`` nor ``.npz``.
        InvalidDemonstrationError: No demonstrations, malformed ones, or different n_dims.
    """
    path = Path(path)
    suffix = _checked_suffix(path)
    records = validate_demonstrations(demos, min_count=1)
    phases = [d.phase for d in records if d.phase is not None]
    flat = _Flat(
        t=np.concatenate([d.t for d in records]),
        y=np.concatenate([d.y for d in records]),
        lengths=[d.n_steps for d in records],
        labels=[d.label for d in records],
        phase=np.concatenate(phases) if len(phases) == len(records) else None,
    )
    write = _write_csv if suffix == ".csv" else _write_npz
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        write(tmp, flat)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def load_demonstrations(path: str | os.PathLike[str]) -> list[Demonstration]:
    """Read demonstrations written by :func:`save_demonstrations` (or a CSV file made elsewhere).

    Args:
        path: A file ending in ``.csv`` or ``.npz``.

    Returns:
        The demonstrations in file order, each with ``t`` of shape (n_steps,) in [s], ``y`` of
        shape (n_steps, n_dims), its label, and ``phase`` of shape (n_steps,) when the file has one.

    Raises:
        FileNotFoundError: There is no file at ``path``.
        ModelFormatError: An unknown suffix, a corrupted or truncated file, a missing column or
            entry, a row with too few or too many fields (as one of another n_dims has), a field
            that is not a number, or an NPZ file of another format version.
        InvalidDemonstrationError: No data, a NaN or infinite value, times not strictly
            increasing within a demonstration, one demonstration with two labels, or a phase
            outside [0, 1].
    """
    path = Path(path)
    read: Callable[[Path], tuple[_Flat, list[int]]]
    read = _read_csv if _checked_suffix(path) == ".csv" else _read_npz
    try:
        flat, ids = read(path)
        bounds = np.cumsum([0, *flat.lengths]).tolist()
        return [
            _demonstration(f"demo {demo_id}", flat, start, stop, label)
            for demo_id, label, start, stop in zip(
                ids, flat.labels, bounds, bounds[1:], strict=False
            )
        ]
    except (InvalidDemonstrationError, ModelFormatError) as err:
        raise type(err)(f"{path.name}: {err}") from err.__cause__


def _checked_suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in _SUFFIXES:
        raise ModelFormatError(
            f"expected a file name ending in {' or '.join(_SUFFIXES)}, got {path.name!r}"
        )
    return suffix


def _demonstration(where: str, flat: _Flat, start: int, stop: int, label: str) -> Demonstration:
    """Samples ``start:stop`` as a checked record; errors name the demonstration (``where``)."""
    phase = None if flat.phase is None else flat.phase[start:stop]
    try:
        demo = Demonstration(t=flat.t[start:stop], y=flat.y[start:stop], label=label, phase=phase)
    except InvalidDemonstrationError as err:
        raise InvalidDemonstrationError(f"{where}: {err}") from None
    if demo.phase is not None:
        outside = np.flatnonzero(~((demo.phase >= 0.0) & (demo.phase <= 1.0)))
        if outside.size:
            i = int(outside[0])
            raise InvalidDemonstrationError(
                f"{where}: expected phase in [0, 1], got {demo.phase[i]} at sample {i}"
            )
    return demo


def _write_csv(path: Path, flat: _Flat) -> None:
    n_dims = flat.y.shape[1]
    header = ["demo", "label", "t", *(f"y{j}" for j in range(n_dims))]
    columns = [flat.t[:, None], flat.y]
    if flat.phase is not None:
        header.append("phase")
        columns.append(flat.phase[:, None])
    ids = np.repeat(np.arange(len(flat.lengths)), flat.lengths).tolist()
    with path.open("x", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(header)
        for demo_id, row in zip(ids, np.hstack(columns).tolist(), strict=True):
            writer.writerow([demo_id, flat.labels[demo_id], *(f"{v:.17g}" for v in row)])


def _write_npz(path: Path, flat: _Flat) -> None:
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


def _read_csv(path: Path) -> tuple[_Flat, list[int]]:
    try:
        with path.open(newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            first = next(reader, None)
            if first is None:
                raise ModelFormatError(f"expected a header line {_CSV_COLUMNS}, got an empty file")
            header = [column.strip() for column in first]
            numbers = _csv_numeric_columns(header)
            groups = _csv_groups(reader, header, numbers)
    except UnicodeDecodeError as err:
        raise ModelFormatError(
            f"expected UTF-8 text, got the byte {err.object[err.start]:#04x} at offset {err.start}"
        ) from None
    except csv.Error as err:
        raise ModelFormatError(f"expected CSV, got a malformed line: {err}") from None
    if not groups:
        raise InvalidDemonstrationError("expected at least one data row, got none")
    data = np.array([row for _, rows in groups.values() for row in rows])
    n_dims = len(numbers) - 1 - ("phase" in header)
    flat = _Flat(
        t=data[:, 0],
        y=data[:, 1 : 1 + n_dims],
        lengths=[len(rows) for _, rows in groups.values()],
        labels=[label for label, _ in groups.values()],
        phase=data[:, -1] if "phase" in header else None,
    )
    return flat, list(groups)


def _csv_numeric_columns(header: list[str]) -> list[int]:
    """Indices of t, y0, ..., y{n_dims-1} and phase (when present) in the header."""
    repeated = sorted({column for column in header if header.count(column) > 1})
    if repeated:
        raise ModelFormatError(f"expected each column once, got {', '.join(repeated)} twice")
    n_dims = sum(1 for column in header if _Y_COLUMN.fullmatch(column))
    expected = ["demo", "label", "t", *(f"y{j}" for j in range(max(n_dims, 1)))]
    missing = [column for column in expected if column not in header]
    unknown = [column for column in header if column not in [*expected, "phase"]]
    if missing or unknown:
        what = f"no {', '.join(missing)}" if missing else f"the unknown {', '.join(unknown)}"
        raise ModelFormatError(
            f"expected a header {_CSV_COLUMNS}, got {','.join(header)!r} with {what}"
        )
    numeric = [*expected[2:], *(["phase"] if "phase" in header else [])]
    return [header.index(column) for column in numeric]


def _csv_groups(
    reader: Iterator[list[str]], header: list[str], numbers: list[int]
) -> dict[int, tuple[str, list[list[float]]]]:
    """Rows grouped by demo id, in order of first appearance: id -> (label, rows of numbers)."""
    i_demo, i_label = header.index("demo"), header.index("label")
    groups: dict[int, tuple[str, list[list[float]]]] = {}
    for row in reader:
        if not row:
            continue  # a blank line
        where = f"line {getattr(reader, 'line_num', '?')}"
        if len(row) != len(header):
            raise ModelFormatError(
                f"{where}: expected {len(header)} fields ({','.join(header)}) like the header, "
                f"got {len(row)}"
            )
        try:
            demo_id = int(row[i_demo])
        except ValueError:
            raise ModelFormatError(
                f"{where}, column demo: expected an integer id, got {row[i_demo]!r}"
            ) from None
        label, rows = groups.setdefault(demo_id, (row[i_label], []))
        if row[i_label] != label:
            raise InvalidDemonstrationError(
                f"{where}: expected the label {label!r} of the earlier rows of demo {demo_id}, "
                f"got {row[i_label]!r}"
            )
        rows.append([_parse_number(row[j], header[j], where) for j in numbers])
    return groups


def _parse_number(text: str, column: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ModelFormatError(
            f"{where}, column {column}: expected a number, got {text!r}"
        ) from None
    if not math.isfinite(value):
        raise InvalidDemonstrationError(
            f"{where}, column {column}: expected a finite number, got {text!r}"
        )
    return value


def _read_npz(path: Path) -> tuple[_Flat, list[int]]:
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
    flat = _Flat(arrays["t"], arrays["y"], lengths.tolist(), labels, arrays.get("phase"))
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
