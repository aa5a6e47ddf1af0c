"""What the synthetic data sets share: checked counts and independent train/test generators."""

from __future__ import annotations

import numpy as np

from phasemp.errors import InvalidParameterError

__all__ = ["checked_count", "split_generators"]


def checked_count(name: str, value: object, minimum: int) -> int:
    """``value`` as an int, if it is an integer (not a bool) of at least ``minimum``.

    Raises:
        InvalidParameterError: Otherwise, naming ``name``.
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise InvalidParameterError(f"expected {name} an integer >= {minimum}, got {value!r}")
    return int(value)


def split_generators(seed: object) -> tuple[np.random.Generator, np.random.Generator]:
    """Independent generators for the training and the test set of one seed (>= 0).

    The test set of a seed does not change with the size of the training set.
    """
    train, test = np.random.default_rng(checked_count("seed", seed, 0)).spawn(2)
    return train, test
