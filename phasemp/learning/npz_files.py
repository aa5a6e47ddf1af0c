"""Reading a model from an ``.npz`` file: without pickle, every failure a ModelFormatError."""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

from phasemp.errors import InvalidParameterError, ModelFormatError

__all__ = ["load_npz_model"]

T = TypeVar("T")


def load_npz_model(path: str | Path, what: str, build: Callable[[dict[str, np.ndarray]], T]) -> T:
    """Read the arrays of ``path`` (``allow_pickle=False``) and build a model from them.

    Args:
        path: The file.
        what: What the file should hold, for messages ("ProMP", "PhaseEstimator").
        build: Makes the model from the arrays; raises ModelFormatError for a file of another
            kind or version, and may raise KeyError, ValueError, TypeError, IndexError or
            InvalidParameterError for an inconsistent one.

    Returns:
        The model.

    Raises:
        ModelFormatError: The file is missing, corrupted, incomplete or inconsistent.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except FileNotFoundError:
        raise ModelFormatError(f"expected a {what} file at {str(path)!r}, found none") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as err:
        raise ModelFormatError(
            f"expected a {what} .npz file at {str(path)!r}, could not read it: {err}"
        ) from None
    try:
        return build(arrays)
    except ModelFormatError:
        raise
    except (KeyError, ValueError, TypeError, IndexError, InvalidParameterError) as err:
        raise ModelFormatError(
            f"expected a complete {what} file at {str(path)!r}, got an inconsistent one: {err!r}"
        ) from None
