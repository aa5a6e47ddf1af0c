"""The neural-network phase estimator of the paper's Perception paragraphs (Eq. 11).

A feed-forward network maps the current time and the most recent samples of a movement to its
current phase. It is trained by Levenberg-Marquardt (:mod:`phasemp.learning.mlp`) on the aligned
phases of the training demonstrations, so that recognition can evaluate each model at the
estimated phase (Eq. 11) instead of integrating over p(phase | t) (Eq. 9).
"""

from __future__ import annotations

import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from phasemp.datasets.demonstration import Demonstration, validate_demonstrations
from phasemp.errors import InvalidParameterError, ModelFormatError, NotFittedError
from phasemp.learning.mlp import ACTIVATIONS, MLP, TrainingHistory, train_levenberg_marquardt

__all__ = ["FORMAT_VERSION", "PhaseEstimator"]

#: Version of the file layout written by :meth:`PhaseEstimator.save`; other versions are refused.
FORMAT_VERSION = 1
_KIND = "phasemp.PhaseEstimator"


def _windows(t: np.ndarray, y: np.ndarray, window: int) -> np.ndarray:
    """Network inputs of every sample: its time, then its causal window of samples.

    Row n is ``[t_n, y_{n-window+1}, ..., y_n]`` (oldest first); before the start of the
    movement the window is padded with the first sample. Shape (n_steps, 1 + window * n_dims).
    """
    idx = np.maximum(np.arange(len(t))[:, None] - np.arange(window - 1, -1, -1)[None, :], 0)
    return np.hstack([t[:, None], y[idx].reshape(len(t), -1)])


def _target_phases(demos: list[Demonstration], source: object) -> list[np.ndarray]:
    """The aligned phase of every sample of every demonstration, from a ProMP or a library."""
    models = getattr(source, "models", None)
    if isinstance(models, Mapping):
        rank: dict[str, int] = {}
        phases = []
        for i, demo in enumerate(demos):
            if demo.label not in models:
                raise InvalidParameterError(
                    f"expected demonstration {i} labelled as a model of the library "
                    f"({', '.join(sorted(models))}), got label {demo.label!r}"
                )
            k = rank[demo.label] = rank.get(demo.label, -1) + 1
            profiles = _profiles(models[demo.label], f"model {demo.label!r}")
            if k >= len(profiles):
                raise InvalidParameterError(
                    f"expected at most {len(profiles)} demonstrations labelled {demo.label!r} "
                    f"(the model's training set), got more"
                )
            phases.append(profiles[k].phase(demo.t))
        return phases
    profiles = _profiles(source, "the ProMP")
    if len(profiles) != len(demos):
        raise InvalidParameterError(
            f"expected the ProMP's training demonstrations ({len(profiles)}), "
            f"got {len(demos)} demonstrations"
        )
    return [p.phase(d.t) for p, d in zip(profiles, demos, strict=True)]


def _profiles(model: object, name: str) -> Sequence[Any]:
    if not hasattr(model, "mean_w_") and not hasattr(model, "profiles_"):
        if not hasattr(model, "fit"):
            raise InvalidParameterError(
                f"expected a fitted ProMP or a MovementLibrary, got {type(model).__name__}"
            )
        raise NotFittedError(f"expected {name} fitted, got an unfitted one: call fit() first")
    return model.profiles_  # type: ignore[attr-defined]


class PhaseEstimator:
    """Estimates the current phase of a movement from its time and its most recent samples.

    Args:
        hidden: Units of each hidden layer (the paper: 40, 20, 10).
        window: Number of most recent samples the network sees (the current one included).
        activation: Hidden activation, "tanh" or "logistic"; the output is always a sigmoid.
        seed: Seed of the validation split, the row subsample and the initial weights.
        max_iter: Most accepted Levenberg-Marquardt steps.
        validation_fraction: Fraction of the demonstrations held out for early stopping, in
            [0, 1); 0 trains for ``max_iter`` steps.
        max_rows: Most training windows in the least-squares problem (a seeded subsample).
        patience: Accepted steps without a lower validation error before stopping.
        progress: Show a tqdm progress bar while training.

    Attributes (after :meth:`fit`):
        n_dims_: Number of dimensions of the movements.
        input_mean_: Mean of each network input, shape (1 + window * n_dims,), in [s] or units
            of y.
        input_std_: Standard deviation of each network input, same shape and units.
        weights_: Network weights, shape (n_weights,).
        history_: Levenberg-Marquardt's loss history.
        validation_demos_: Indices of the demonstrations held out for validation.
    """

    def __init__(
        self,
        hidden: Sequence[int] = (40, 20, 10),
        window: int = 20,
        activation: str = "tanh",
        seed: int = 0,
        max_iter: int = 100,
        validation_fraction: float = 0.2,
        max_rows: int = 3000,
        patience: int = 6,
        progress: bool = False,
    ) -> None:
        self.hidden = tuple(int(h) for h in hidden)
        if not self.hidden or min(self.hidden) < 1:
            raise InvalidParameterError(f"expected hidden layer sizes >= 1, got {hidden!r}")
        if activation not in ACTIVATIONS:
            raise InvalidParameterError(
                f"expected activation one of {', '.join(ACTIVATIONS)}, got {activation!r}"
            )
        for name, value in (("window", window), ("max_iter", max_iter), ("max_rows", max_rows)):
            if int(value) != value or value < 1:
                raise InvalidParameterError(f"expected {name} an integer >= 1, got {value!r}")
        if not 0.0 <= validation_fraction < 1.0:
            raise InvalidParameterError(
                f"expected validation_fraction in [0, 1), got {validation_fraction!r}"
            )
        self.window, self.activation, self.seed = int(window), activation, int(seed)
        self.max_iter, self.max_rows, self.patience = int(max_iter), int(max_rows), int(patience)
        self.validation_fraction = float(validation_fraction)
        self.progress = progress

    @property
    def network(self) -> MLP:
        """The architecture (needs ``n_dims_``, so only after :meth:`fit`)."""
        if not hasattr(self, "n_dims_"):
            self._check_fitted()
        return MLP((1 + self.window * self.n_dims_, *self.hidden, 1), self.activation)

    def fit(self, demos: Sequence[object], promp_or_library: object) -> PhaseEstimator:
        """Train the network on the aligned phases of the training demonstrations.

        Args:
            demos: The training demonstrations (t of shape (n_steps,) in [s], y of shape
                (n_steps, n_dims)), in the order the models were fitted on them.
            promp_or_library: A ProMP fitted on ``demos`` (its i-th profile is the i-th demo's),
                or a MovementLibrary whose models were fitted on the demos of their label, in
                order.

        Returns:
            self.

        Raises:
            InvalidDemonstrationError: Malformed demonstrations.
            InvalidParameterError: Demonstrations that do not match the models.
            NotFittedError: An unfitted ProMP.
        """
        records = validate_demonstrations(demos, min_count=1)
        targets = _target_phases(records, promp_or_library)
        n_dims = records[0].n_dims
        rng = np.random.default_rng(self.seed)
        n_val = int(round(self.validation_fraction * len(records)))
        n_val = min(n_val, len(records) - 1)
        order = rng.permutation(len(records))
        val, train = np.sort(order[:n_val]), np.sort(order[n_val:])
        rows = [_windows(d.t, d.y, self.window) for d in records]
        X = np.vstack([rows[i] for i in train])
        target = np.concatenate([targets[i] for i in train])
        self.n_dims_ = n_dims
        self.input_mean_ = X.mean(axis=0)
        std = X.std(axis=0)
        self.input_std_ = np.where(std > 1e-12 * (1.0 + np.abs(self.input_mean_)), std, 1.0)
        if len(X) > self.max_rows:
            keep = np.sort(rng.choice(len(X), self.max_rows, replace=False))
            X, target = X[keep], target[keep]
        validation = None
        if n_val:
            Xv = np.vstack([rows[i] for i in val])
            validation = (self._normalise(Xv), np.concatenate([targets[i] for i in val]))
        net = self.network
        self.weights_, self.history_ = train_levenberg_marquardt(
            net,
            net.init_weights(rng),
            (self._normalise(X), target),
            validation,
            max_iter=self.max_iter,
            patience=self.patience,
            progress=self.progress,
        )
        self.validation_demos_ = val
        return self

    def _normalise(self, X: np.ndarray) -> np.ndarray:
        return (X - self.input_mean_) / self.input_std_

    def _check_fitted(self) -> None:
        if not hasattr(self, "weights_"):
            raise NotFittedError(
                "expected a fitted PhaseEstimator, got an unfitted one: call fit() or load()"
            )

    def predict(self, t: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Phase of every sample of a (partial) movement, each seeing only its past.

        Args:
            t: Sample times, shape (n_steps,), in [s] from the onset of the movement.
            y: Samples, shape (n_steps, n_dims).

        Returns:
            Estimated phases, shape (n_steps,), in (0, 1).

        Raises:
            NotFittedError: Before :meth:`fit` or :meth:`load`.
            InvalidParameterError: Shapes that do not match, or non-finite values.
        """
        self._check_fitted()
        t_arr, y_arr = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
        if y_arr.ndim == 1 and self.n_dims_ == 1:
            y_arr = y_arr[:, None]
        if t_arr.ndim != 1 or len(t_arr) < 1:
            raise InvalidParameterError(f"expected t of shape (n_steps,), got {t_arr.shape}")
        if y_arr.ndim != 2 or y_arr.shape[1] != self.n_dims_:
            raise InvalidParameterError(
                f"expected y of shape (n_steps, {self.n_dims_}) (n_dims={self.n_dims_}), "
                f"got shape {y_arr.shape}"
            )
        if y_arr.shape[0] != t_arr.shape[0]:
            raise InvalidParameterError(
                f"expected t and y of the same length, got {len(t_arr)} times and "
                f"{len(y_arr)} samples"
            )
        if not (np.all(np.isfinite(t_arr)) and np.all(np.isfinite(y_arr))):
            raise InvalidParameterError("expected finite t and y, got NaN or infinite values")
        X = self._normalise(_windows(t_arr, y_arr, self.window))
        return self.network.forward(self.weights_, X)

    def estimate(self, t: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Same as :meth:`predict`: the ``phase_estimate`` callable of recognition."""
        return self.predict(t, y)

    __call__ = estimate

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> None:
        """Write the fitted estimator to an ``.npz`` file (no pickled objects).

        Raises:
            NotFittedError: Before :meth:`fit`.
        """
        self._check_fitted()
        h = self.history_
        out = {
            "format_version": np.array(FORMAT_VERSION),
            "kind": np.array(_KIND),
            "hidden": np.array(self.hidden, dtype=np.int64),
            "activation": np.array(self.activation),
            "settings": np.array(
                [self.window, self.seed, self.max_iter, self.max_rows, self.patience], np.int64
            ),
            "validation_fraction": np.array(self.validation_fraction),
            "n_dims": np.array(self.n_dims_),
            "input_mean": self.input_mean_,
            "input_std": self.input_std_,
            "weights": self.weights_,
            "validation_demos": self.validation_demos_,
            "history": np.array([h.loss, h.val_loss or [np.nan] * len(h.loss), h.mu]),
            "history_info": np.array([str(h.best), h.stop]),
        }
        with open(path, "wb") as fh:
            np.savez(fh, **out)

    @classmethod
    def load(cls, path: str | Path) -> PhaseEstimator:
        """Read an estimator written by :meth:`save`.

        Raises:
            ModelFormatError: A missing, corrupted or incomplete file, or another kind or format
                version.
        """
        try:
            with np.load(path, allow_pickle=False) as data:
                a = {key: data[key] for key in data.files}
        except FileNotFoundError:
            raise ModelFormatError(
                f"expected a PhaseEstimator file at {str(path)!r}, found none"
            ) from None
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as err:
            raise ModelFormatError(
                f"expected a PhaseEstimator .npz file at {str(path)!r}, could not read it: {err}"
            ) from None
        try:
            return cls._from_arrays(a)
        except ModelFormatError:
            raise
        except (KeyError, ValueError, TypeError, IndexError, InvalidParameterError) as err:
            raise ModelFormatError(
                f"expected a complete PhaseEstimator file at {str(path)!r}, got an inconsistent "
                f"one: {err!r}"
            ) from None

    @classmethod
    def _from_arrays(cls, a: dict[str, np.ndarray]) -> PhaseEstimator:
        kind, version = str(a["kind"]), int(a["format_version"])
        if kind != _KIND:
            raise ModelFormatError(f"expected a file of kind {_KIND!r}, got {kind!r}")
        if version != FORMAT_VERSION:
            raise ModelFormatError(
                f"expected PhaseEstimator format version {FORMAT_VERSION}, got version {version}"
            )
        window, seed, max_iter, max_rows, patience = (int(v) for v in a["settings"])
        new = cls(
            [int(h) for h in a["hidden"]], window, str(a["activation"]), seed, max_iter,
            float(a["validation_fraction"]), max_rows, patience,
        )  # fmt: skip
        new.n_dims_ = int(a["n_dims"])
        n_inputs = 1 + window * new.n_dims_
        new.input_mean_, new.input_std_ = a["input_mean"], a["input_std"]
        new.weights_ = a["weights"].astype(float)
        if new.input_mean_.shape != (n_inputs,) or new.input_std_.shape != (n_inputs,):
            raise ModelFormatError(f"expected input normalisation of shape ({n_inputs},)")
        if new.weights_.shape != (new.network.n_weights,):
            raise ModelFormatError(
                f"expected {new.network.n_weights} weights, got shape {new.weights_.shape}"
            )
        loss, val_loss, mu = (list(map(float, row)) for row in a["history"])
        has_val = not np.all(np.isnan(val_loss))
        best, stop = a["history_info"]
        new.history_ = TrainingHistory(loss, val_loss if has_val else [], mu, int(best), str(stop))
        new.validation_demos_ = a["validation_demos"].astype(np.int64)
        return new

    def __repr__(self) -> str:
        state = "fitted" if hasattr(self, "weights_") else "not fitted"
        return (
            f"PhaseEstimator(hidden={self.hidden}, window={self.window}, "
            f"activation={self.activation!r}; {state})"
        )
