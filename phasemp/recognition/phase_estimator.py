"""The neural-network phase estimator of the paper's Perception paragraphs (Eq. 11).

A feed-forward network maps the current time and the most recent samples of a movement to its
current phase. It is trained by Levenberg-Marquardt (:mod:`phasemp.recognition.mlp`) on the aligned
phases of the training demonstrations, so that recognition can evaluate each model at the
estimated phase (Eq. 11) instead of integrating over p(phase | t) (Eq. 9): pass the estimator as
``phase_estimate`` of ``MovementLibrary.recognize(..., method="estimate")``.

Choices the paper leaves open: the window holds the ``window`` most recent samples, the current
one included, and is padded with the first sample at the start of a movement; every input is
standardised with the training set's mean and deviation; the output is a sigmoid, so the phase
stays in (0, 1); the least-squares problem uses a seeded subsample of the training windows
(consecutive windows overlap and say nearly the same); whole demonstrations are held out for early
stopping, spread over the classes; each training demonstration adds time-warped copies of itself
(docs/design.md, "Perception": with few demonstrations of many classes the network otherwise learns
each demonstration's own timing).
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from phasemp.demonstration import Demonstration, validate_demonstrations
from phasemp.errors import InvalidParameterError, NotFittedError
from phasemp.io.npz import build_from, read_npz, write_npz
from phasemp.recognition.mlp import ACTIVATIONS, MLP, train_levenberg_marquardt
from phasemp.recognition.phase_estimator_arrays import KIND, decode, encode
from phasemp.threads import one_blas_thread

__all__ = ["PhaseEstimator"]

WEIGHT_DECAY = 0.0
"""Default weight decay of the training objective."""

AUGMENT = 3
"""Default number of time-warped copies of each training demonstration.

Three, because a class of few demonstrations shows the network few timings of it. With the
copies and the validation split spread over the classes, the held-out phase error on 30 classes
of strokes with four demonstrations each fell from 0.062 to 0.053 (that of the first four
classes' test recordings from 0.062 to 0.044; with 4 classes from 0.041 to 0.034), and on
reaching (25 of each of 4 classes) it stayed where it was (0.0080, 0.0076); medians over two
network seeds in benchmarks/bench_phase_estimator.py.
"""


def _windows(t: np.ndarray, y: np.ndarray, window: int, start: int = 0) -> np.ndarray:
    """Network inputs of samples ``start`` to the last: time, then the causal window of samples.

    Row n is ``[t_n, y_{n-window+1}, ..., y_n]`` (oldest first); before the start of the
    movement the window is padded with the first sample. Shape (n_steps - start,
    1 + window * n_dims).
    """
    if start == len(t) - 1:  # one row, a stream's update
        first = start - window + 1
        past = y[first:] if first >= 0 else np.vstack([np.repeat(y[:1], -first, axis=0), y])
        return np.concatenate([t[start:], past.reshape(-1)])[None, :]
    rows = np.arange(start, len(t))
    idx = np.maximum(rows[:, None] - np.arange(window - 1, -1, -1)[None, :], 0)
    return np.hstack([t[rows, None], y[idx].reshape(len(rows), -1)])


def _time_warped(
    demo: Demonstration, phase: np.ndarray, rng: np.random.Generator, copies: int
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``copies`` time-warped copies of a demonstration: (t, y, phase) each.

    Copy c reads the demonstration at ``u = t_0 + shift + speed * (t - t_0)`` (clamped to the
    recording), speed log-uniform in [0.8, 1.25] and shift uniform within +-10 % of the
    recording, at the demonstration's own times: the same movement faster or slower, earlier or
    later, its phase read at the same u.
    """
    t, y = demo.t, demo.y
    span = t[-1] - t[0]
    out = []
    for _ in range(copies):
        speed = float(np.exp(rng.uniform(np.log(0.8), np.log(1.25))))
        shift = float(rng.uniform(-0.1, 0.1)) * span
        u = np.clip(t[0] + shift + speed * (t - t[0]), t[0], t[-1])
        warped = np.column_stack([np.interp(u, t, col) for col in y.T])
        out.append((t, warped, np.interp(u, t, phase)))
    return out


def _validation_split(
    demos: list[Demonstration], fraction: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the validation and training demonstrations, each sorted.

    ``round(fraction * n_demos)`` demonstrations (at most all but one) are held out, spread over
    the classes in turn (a random order of the classes, a random demonstration of each), so that
    no class gives more than one demonstration before every class has given one: with four
    demonstrations of each of many classes, a plain random split leaves some classes one or two
    to train on.
    """
    n_val = min(int(round(fraction * len(demos))), len(demos) - 1)
    labels = np.array([d.label for d in demos])
    classes = rng.permutation(np.unique(labels))
    queues = [list(rng.permutation(np.flatnonzero(labels == c))) for c in classes]
    order = [q[k] for k in range(max(map(len, queues))) for q in queues if k < len(q)]
    val = np.sort(np.array(order[:n_val], dtype=np.int64))
    return val, np.setdiff1d(np.arange(len(demos)), val)


def _target_phases(demos: list[Demonstration], source: object) -> list[np.ndarray]:
    """The aligned phase of every sample of every demonstration, from a ProMP or a library."""
    models = getattr(source, "models", None)
    if models is None:
        profiles = _profiles(source, "the ProMP")
        if len(profiles) != len(demos):
            raise InvalidParameterError(
                f"expected the ProMP's {len(profiles)} training demonstrations, "
                f"got {len(demos)} demonstrations"
            )
        return [p.phase(d.t) for p, d in zip(profiles, demos, strict=True)]
    if not isinstance(models, Mapping):  # MovementLibrary: labels and models in one order
        models = dict(zip(source.labels, models, strict=True))  # type: ignore[attr-defined]
    rank: dict[str, int] = {}
    phases = []
    for i, demo in enumerate(demos):
        if demo.label not in models:
            raise InvalidParameterError(
                f"expected demonstration {i} labelled as a class of the library "
                f"({', '.join(sorted(models))}), got label {demo.label!r}"
            )
        k = rank[demo.label] = rank.get(demo.label, -1) + 1
        profiles = _profiles(models[demo.label], f"the model of {demo.label!r}")
        if k >= len(profiles):
            raise InvalidParameterError(
                f"expected at most {len(profiles)} demonstrations labelled {demo.label!r} (the "
                f"model's training set), got more"
            )
        phases.append(profiles[k].phase(demo.t))
    return phases


def _profiles(model: object, name: str) -> Sequence[Any]:
    if not hasattr(model, "profiles_"):
        if hasattr(model, "fit"):
            raise NotFittedError(f"expected {name} fitted, got an unfitted one: call fit() first")
        raise InvalidParameterError(
            f"expected a fitted ProMP or a MovementLibrary, got {type(model).__name__}"
        )
    return model.profiles_


class PhaseEstimator:
    """Estimates the current phase of a movement from its time and its most recent samples.

    Args:
        hidden: Units of each hidden layer (the paper: 40, 20, 10).
        window: Number of most recent samples the network sees (the current one included).
        activation: Hidden activation, "tanh" or "logistic"; the output is always a sigmoid.
        seed: Seed of the validation split, the row subsample and the initial weights.
        max_iter: Most accepted Levenberg-Marquardt steps.
        validation_fraction: Fraction of the demonstrations held out for early stopping, in
            [0, 1), spread over the classes (one of each class before a second of any);
            0 trains for ``max_iter`` steps.
        max_rows: Most training windows in the least-squares problem (a seeded subsample).
        patience: Accepted steps without a lower validation error before stopping.
        augment: Time-warped copies of each training demonstration added to the training
            windows (faster or slower by up to 25 %, earlier or later by up to 10 % of the
            recording; its phase warped alike): few demonstrations of many classes then show
            the network more than their own timings. 0 trains on the demonstrations alone.
        weight_decay: Weight of ``|theta|^2`` beside the squared phase errors of the
            training windows (>= 0; see :func:`~phasemp.recognition.mlp.
            train_levenberg_marquardt`).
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
        max_rows: int = 1500,
        patience: int = 12,
        weight_decay: float = WEIGHT_DECAY,
        augment: int = AUGMENT,
        progress: bool = False,
    ) -> None:
        self.hidden = tuple(int(h) for h in hidden)
        if not self.hidden or min(self.hidden) < 1:
            raise InvalidParameterError(f"expected hidden layer sizes >= 1, got {hidden!r}")
        if activation not in ACTIVATIONS:
            raise InvalidParameterError(
                f"expected activation one of {', '.join(ACTIVATIONS)}, got {activation!r}"
            )
        counts = {
            "window": window,
            "max_iter": max_iter,
            "max_rows": max_rows,
            "patience": patience,
        }
        for name, value in counts.items():
            if int(value) != value or value < 1:
                raise InvalidParameterError(f"expected {name} an integer >= 1, got {value!r}")
        if not 0.0 <= validation_fraction < 1.0:
            raise InvalidParameterError(
                f"expected validation_fraction in [0, 1), got {validation_fraction!r}"
            )
        self.window, self.activation, self.seed = int(window), activation, int(seed)
        self.max_iter, self.max_rows, self.patience = int(max_iter), int(max_rows), int(patience)
        self.validation_fraction = float(validation_fraction)
        if not (np.isfinite(weight_decay) and weight_decay >= 0):
            raise InvalidParameterError(f"expected weight_decay >= 0, got {weight_decay!r}")
        self.weight_decay = float(weight_decay)
        if isinstance(augment, bool) or int(augment) != augment or augment < 0:
            raise InvalidParameterError(f"expected augment an integer >= 0, got {augment!r}")
        self.augment = int(augment)
        self.progress = progress
        self._local = threading.local()  # each thread's last estimate(); see estimate()

    @property
    def network(self) -> MLP:
        """The architecture, input ``1 + window * n_dims_`` (only after :meth:`fit`)."""
        if not hasattr(self, "n_dims_"):
            self._check_fitted()
        return MLP((1 + self.window * self.n_dims_, *self.hidden, 1), self.activation)

    @one_blas_thread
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
        rng = np.random.default_rng(self.seed)
        val, train = _validation_split(records, self.validation_fraction, rng)
        n_val = len(val)
        rows = [_windows(d.t, d.y, self.window) for d in records]
        X = np.vstack([rows[i] for i in train])
        target = np.concatenate([targets[i] for i in train])
        if self.augment:
            extra = [
                c for i in train for c in _time_warped(records[i], targets[i], rng, self.augment)
            ]
            X = np.vstack([X, *(_windows(t, y, self.window) for t, y, _ in extra)])
            target = np.concatenate([target, *(p for _, _, p in extra)])
        mean, std = X.mean(axis=0), X.std(axis=0)
        std = np.where(std > 1e-12 * (1.0 + np.abs(mean)), std, 1.0)
        if len(X) > self.max_rows:
            keep = np.sort(rng.choice(len(X), self.max_rows, replace=False))
            X, target = X[keep], target[keep]
        validation = None
        if n_val:
            Xv = np.vstack([rows[i] for i in val])
            validation = ((Xv - mean) / std, np.concatenate([targets[i] for i in val]))
        net = MLP((X.shape[1], *self.hidden, 1), self.activation)
        weights, history = train_levenberg_marquardt(
            net,
            net.init_weights(rng),
            ((X - mean) / std, target),
            validation,
            max_iter=self.max_iter,
            patience=self.patience,
            weight_decay=self.weight_decay,
            progress=self.progress,
        )
        self.n_dims_, self.input_mean_, self.input_std_ = records[0].n_dims, mean, std
        self.weights_, self.history_, self.validation_demos_ = weights, history, val
        self._local = threading.local()
        return self

    def _normalise(self, X: np.ndarray) -> np.ndarray:
        return (X - self.input_mean_) / self.input_std_

    def _check_fitted(self) -> None:
        if not hasattr(self, "weights_"):
            raise NotFittedError(
                "expected a fitted PhaseEstimator, got an unfitted one: call fit() or load()"
            )

    @one_blas_thread
    def predict(self, t: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Phase of every sample of a (partial) movement, each seeing only its past.

        Args:
            t: Sample times, shape (n_steps,), in [s] from the onset of the movement.
            y: Samples, shape (n_steps, n_dims); NaN entries are missing.

        Returns:
            Estimated phases, shape (n_steps,), in (0, 1); NaN for every sample whose window
            holds a missing entry (recognition then falls back to the integral).

        Raises:
            NotFittedError: Before :meth:`fit` or :meth:`load`.
            InvalidParameterError: Shapes that do not match, or non-finite values.
        """
        t_arr, y_arr = self._checked(t, y)
        return self._forward(t_arr, y_arr, 0)

    def estimate(self, t: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Same as :meth:`predict`, as the ``phase_estimate`` callable of recognition.

        A stream calls it with all samples so far at every update: when ``t`` and ``y`` extend
        the previous call's, only the new samples go through the network (the others are
        remembered, by each thread for itself), so an update costs one sample's forward pass,
        not the whole history's.
        """
        t_arr, y_arr = self._checked(t, y)
        start, head = 0, np.empty(0)
        last = getattr(self._local, "last", None)
        if last is not None:
            t_old, y_old, phase_old = last
            n = len(t_old)
            if n <= len(t_arr) and np.array_equal(t_old, t_arr[:n]):
                if np.array_equal(y_old, y_arr[:n], equal_nan=True):
                    start, head = n, phase_old
        phase = np.concatenate([head, self._forward(t_arr, y_arr, start)])
        self._local.last = (t_arr.copy(), y_arr.copy(), phase.copy())
        return phase

    def estimate_latest(self, t: ArrayLike, y: ArrayLike) -> float:
        """Phase of the last sample only, from its causal window (the streaming fast path).

        Args:
            t: Times, shape (n_steps,), in [s]; at least the last ``window`` are needed for
                the same value as :meth:`predict` on the whole movement.
            y: Samples, shape (n_steps, n_dims).

        Returns:
            The phase of the last sample, in [0, 1] (NaN when its window holds NaN).
        """
        t_arr, y_arr = self._checked(t, y)
        return float(self._forward(t_arr, y_arr, len(t_arr) - 1)[0])

    def _checked(self, t: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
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
        if not np.isfinite(t_arr).all() or np.isinf(y_arr).any():  # methods: 2 us less
            raise InvalidParameterError("expected finite t and y (NaN for missing), got inf")
        return t_arr, y_arr

    def _forward(self, t: np.ndarray, y: np.ndarray, start: int) -> np.ndarray:
        """Phases of samples ``start`` to the last, shape (n_steps - start,)."""
        if start >= len(t):
            return np.empty(0)
        X = self._normalise(_windows(t, y, self.window, start))
        network, layers = self._unpacked()
        return network.outputs(layers, X)

    def _unpacked(self) -> tuple[MLP, list[tuple[np.ndarray, np.ndarray]]]:
        """The architecture and the weights split by layer, made once for each ``weights_``.

        Kept beside the array they were made from, so that weights set anew (by fit or load)
        are split anew; threads racing here make equal ones and keep either.
        """
        cached = self.__dict__.get("_split")
        if cached is None or cached[0] is not self.weights_:
            network = self.network
            cached = (self.weights_, network, network.layers(self.weights_))
            self._split = cached
        return cached[1], cached[2]

    __call__ = estimate

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> None:
        """Write the fitted estimator to an ``.npz`` file (no pickled objects, versioned; atomic).

        Raises:
            NotFittedError: Before :meth:`fit`.
        """
        self._check_fitted()
        settings = {
            "hidden": self.hidden,
            "activation": self.activation,
            "validation_fraction": self.validation_fraction,
            "window": self.window,
            "seed": self.seed,
            "max_iter": self.max_iter,
            "max_rows": self.max_rows,
            "patience": self.patience,
            "weight_decay": self.weight_decay,
            "augment": self.augment,
        }
        fitted = {name: value for name, value in vars(self).items() if name.endswith("_")}
        write_npz(path, KIND, encode(settings, fitted))

    @classmethod
    def load(cls, path: str | Path) -> PhaseEstimator:
        """Read an estimator written by :meth:`save`.

        Raises:
            MissingFileError: There is no file at ``path``.
            ModelFormatError: A corrupted or inconsistent file, or another kind or format
                version.
        """
        arrays = read_npz(path, KIND)

        def build() -> PhaseEstimator:
            settings, fitted = decode(arrays)
            estimator = cls(**settings)
            vars(estimator).update(fitted)
            return estimator

        return build_from("PhaseEstimator", path, build)

    def __getstate__(self) -> dict[str, Any]:
        """The settings and learned arrays; not what :meth:`estimate` remembers, nor the split."""
        state = dict(self.__dict__)
        state.pop("_local", None)
        state.pop("_split", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._local = threading.local()

    def __repr__(self) -> str:
        state = "fitted" if hasattr(self, "weights_") else "not fitted"
        return (
            f"PhaseEstimator(hidden={self.hidden}, window={self.window}, "
            f"activation={self.activation!r}; {state})"
        )
