"""A small feed-forward network with a sigmoid output, trained by Levenberg-Marquardt.

The network of the paper's Perception paragraph (Section 3): fully connected hidden layers with a
smooth activation and one sigmoid output in (0, 1). Its weights are one flat vector, layer after
layer, each layer's weight matrix (n_out, n_in) row-major followed by its biases (n_out,).

The Jacobian of the outputs with respect to every weight is computed analytically by
backpropagation, for all samples at once. Levenberg-Marquardt solves
``(J^T J + mu I) step = J^T r`` by Cholesky (or its dual form ``J^T (J J^T + mu I)^-1 r`` when
there are fewer samples than weights), accepts a step only if it lowers the squared error
(then ``mu`` shrinks) and otherwise raises ``mu``; the validation error stops it early. An
optional weight decay adds ``decay |theta|^2`` to the squared error.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np
from scipy import linalg
from tqdm.auto import tqdm

__all__ = ["ACTIVATIONS", "MLP", "TrainingHistory", "train_levenberg_marquardt"]

# Each activation as (function of the pre-activation, derivative as a function of its output).
_Act = tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]


def _logistic(z: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * z))  # the logistic function, without overflow


ACTIVATIONS: dict[str, _Act] = {
    "tanh": (np.tanh, lambda a: 1.0 - a * a),
    "logistic": (_logistic, lambda a: a * (1.0 - a)),
}
"""Hidden-layer activations by name."""


@dataclass(frozen=True)
class MLP:
    """The architecture of a network: layer sizes and hidden activation.

    Attributes:
        sizes: Number of units per layer, input first, output (1) last.
        activation: Name of the hidden activation, a key of :data:`ACTIVATIONS`.
    """

    sizes: tuple[int, ...]
    activation: str = "tanh"

    @property
    def n_weights(self) -> int:
        """Number of weights and biases."""
        return sum((n_in + 1) * n_out for n_in, n_out in pairwise(self.sizes))

    def init_weights(self, rng: np.random.Generator) -> np.ndarray:
        """Glorot-uniform weights and zero biases, shape (n_weights,)."""
        parts = []
        for n_in, n_out in pairwise(self.sizes):
            limit = np.sqrt(6.0 / (n_in + n_out))
            parts += [rng.uniform(-limit, limit, n_in * n_out), np.zeros(n_out)]
        return np.concatenate(parts)

    def layers(self, theta: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each layer's weight matrix, shape (n_out, n_in), and biases, (n_out,): views of theta.

        Args:
            theta: Weights, shape (n_weights,).
        """
        layers, start = [], 0
        for n_in, n_out in pairwise(self.sizes):
            W = theta[start : start + n_in * n_out].reshape(n_out, n_in)
            start += n_in * n_out
            layers.append((W, theta[start : start + n_out]))
            start += n_out
        return layers

    def _activations(
        self, layers: list[tuple[np.ndarray, np.ndarray]], X: np.ndarray
    ) -> list[np.ndarray]:
        act = ACTIVATIONS[self.activation][0]
        outputs = [X]
        for k, (W, b) in enumerate(layers):
            z = outputs[-1] @ W.T + b
            outputs.append(_logistic(z) if k == len(layers) - 1 else act(z))
        return outputs

    def forward(self, theta: np.ndarray, X: np.ndarray) -> np.ndarray:
        """Outputs of the network.

        Args:
            theta: Weights, shape (n_weights,).
            X: Inputs, shape (n_rows, sizes[0]).

        Returns:
            Outputs in (0, 1), shape (n_rows,).
        """
        return self.outputs(self.layers(theta), X)

    def outputs(self, layers: list[tuple[np.ndarray, np.ndarray]], X: np.ndarray) -> np.ndarray:
        """:meth:`forward` with the weights already split by :meth:`layers`.

        A fixed network evaluated row by row (a stream's phase estimates) splits its weights
        once: that took 3 of the 20 us of one row's forward pass (40, 20, 10 hidden units). One
        row goes through matrix-vector products: 7.1 us against 9.2 us as a (1, n) matrix
        (minima of 7 runs of 20000), and the same bits (500 random rows: OpenBLAS computes a
        one-row matrix product as a matrix-vector product).

        Args:
            layers: From :meth:`layers`.
            X: Inputs, shape (n_rows, sizes[0]).

        Returns:
            Outputs in (0, 1), shape (n_rows,).
        """
        if len(X) != 1:
            return self._activations(layers, X)[-1][:, 0]
        act, z = ACTIVATIONS[self.activation][0], X[0]
        for W, b in layers[:-1]:
            z = act(W @ z + b)
        W, b = layers[-1]
        return _logistic(W @ z + b)

    def jacobian(self, theta: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Outputs and their analytic Jacobian with respect to the weights (backpropagation).

        Args:
            theta: Weights, shape (n_weights,).
            X: Inputs, shape (n_rows, sizes[0]).

        Returns:
            The outputs, shape (n_rows,), and ``d output / d theta``, shape (n_rows, n_weights).
        """
        derivative = ACTIVATIONS[self.activation][1]
        layers = self.layers(theta)
        outputs = self._activations(layers, X)
        out = outputs[-1]
        J = np.empty((X.shape[0], self.n_weights))
        delta = out * (1.0 - out)  # d out / d z of the output layer, shape (n_rows, 1)
        end = self.n_weights
        for k in range(len(layers) - 1, -1, -1):
            W, _ = layers[k]
            n_out, n_in = W.shape
            J[:, end - n_out : end] = delta
            end -= n_out
            J[:, end - n_out * n_in : end] = (delta[:, :, None] * outputs[k][:, None, :]).reshape(
                -1, n_out * n_in
            )
            end -= n_out * n_in
            if k > 0:
                delta = (delta @ W) * derivative(outputs[k])
        return out[:, 0], J


@dataclass
class TrainingHistory:
    """What Levenberg-Marquardt did, one entry per accepted step (the initial point first).

    Attributes:
        loss: The training objective after each accepted step, the mean squared error plus
            ``weight_decay |theta|^2 / n_rows``; strictly decreasing.
        val_loss: Mean squared validation error after each accepted step (empty without one).
        mu: Damping used for each accepted step (NaN for the initial point).
        best: Index of the entry whose weights were kept (lowest validation error).
        stop: Why training stopped: "max_iter", "validation" (early stopping) or "mu_max".
        rejected: Number of rejected trial steps (each costs a Cholesky factorisation).
    """

    loss: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)
    mu: list[float] = field(default_factory=list)
    best: int = 0
    stop: str = ""
    rejected: int = 0


def _lm_step(
    J: np.ndarray, r: np.ndarray, mu: float, gram: np.ndarray, decay: float, theta: np.ndarray
) -> np.ndarray | None:
    """Solve the damped normal equations by Cholesky; None if not positive definite.

    ``(J^T J + (mu + decay) I) step = J^T r + decay theta``: the Gauss-Newton step of
    ``|r|^2 + decay |theta|^2``. In the dual form (fewer rows than weights) with ``c = mu +
    decay``: ``step = J^T (J J^T + c I)^-1 r + decay / c (theta - J^T (J J^T + c I)^-1 J
    theta)`` (the push-through identity).
    """
    damped = gram.copy()
    c = mu + decay
    damped.flat[:: gram.shape[0] + 1] += c
    try:
        factor = linalg.cho_factor(damped, overwrite_a=True, check_finite=False)
    except linalg.LinAlgError:
        return None
    if gram.shape[0] == J.shape[1]:  # primal
        return linalg.cho_solve(factor, J.T @ r + decay * theta, check_finite=False)
    step = J.T @ linalg.cho_solve(factor, r, check_finite=False)  # dual
    if decay:
        back = J.T @ linalg.cho_solve(factor, J @ theta, check_finite=False)
        step += (decay / c) * (theta - back)
    return step


def train_levenberg_marquardt(
    net: MLP,
    theta: np.ndarray,
    data: tuple[np.ndarray, np.ndarray],
    validation: tuple[np.ndarray, np.ndarray] | None = None,
    *,
    max_iter: int = 100,
    patience: int = 6,
    mu: float = 1e-3,
    mu_dec: float = 0.3,
    mu_inc: float = 10.0,
    mu_max: float = 1e10,
    weight_decay: float = 0.0,
    progress: bool = False,
) -> tuple[np.ndarray, TrainingHistory]:
    """Fit the network's weights to targets in [0, 1] by least squares.

    Args:
        net: The architecture.
        theta: Initial weights, shape (n_weights,).
        data: Training inputs, shape (n_rows, sizes[0]), and targets, shape (n_rows,).
        validation: Validation inputs and targets (same layout), for early stopping.
        max_iter: Most accepted steps.
        patience: Stop after this many accepted steps without a lower validation error.
        mu: Initial damping.
        mu_dec: Factor on the damping after an accepted step, in (0, 1); larger than the
            classic 0.1, which here is followed by a rejected trial (a wasted Cholesky) about
            every other step.
        mu_inc: Factor on the damping after a rejected step, > 1.
        mu_max: Stop when the damping exceeds this (no step lowers the error).
        weight_decay: ``decay`` of the objective ``|r|^2 + decay |theta|^2`` (>= 0): a prior
            on small weights, so that a network trained on few movements of many classes
            does not fit each training window exactly.
        progress: Show a tqdm progress bar.

    Returns:
        The weights with the lowest validation error (the last ones without validation), shape
        (n_weights,), and the history.
    """
    X, target = data

    def mse(th: np.ndarray, inputs: np.ndarray, t: np.ndarray) -> float:
        return float(np.mean((net.forward(th, inputs) - t) ** 2))

    def objective(th: np.ndarray) -> float:
        return mse(th, X, target) + weight_decay * float(th @ th) / len(X)

    loss = objective(theta)
    hist = TrainingHistory([loss], [mse(theta, *validation)] if validation else [], [np.nan])
    best_theta, fails = theta.copy(), 0
    bar = tqdm(total=max_iter, desc="Levenberg-Marquardt", disable=not progress, leave=False)
    hist.stop = "max_iter"
    for _ in range(max_iter):
        out, J = net.jacobian(theta, X)
        r = out - target
        gram = J.T @ J if J.shape[0] >= J.shape[1] else J @ J.T
        while mu <= mu_max:
            step = _lm_step(J, r, mu, gram, weight_decay, theta)
            trial = theta if step is None else theta - step
            trial_loss = np.inf if step is None else objective(trial)
            if trial_loss < loss:
                break
            mu *= mu_inc
            hist.rejected += 1
        if mu > mu_max:
            hist.stop = "mu_max"
            break
        theta, loss = trial, trial_loss
        hist.loss.append(loss)
        hist.mu.append(mu)
        mu = max(mu * mu_dec, 1e-20)
        bar.update()
        if validation is None:
            best_theta, hist.best = theta, len(hist.loss) - 1
            continue
        hist.val_loss.append(mse(theta, *validation))
        bar.set_postfix(loss=f"{loss:.2e}", val=f"{hist.val_loss[-1]:.2e}")
        if hist.val_loss[-1] < hist.val_loss[hist.best]:
            best_theta, hist.best, fails = theta, len(hist.loss) - 1, 0
        elif (fails := fails + 1) >= patience:
            hist.stop = "validation"
            break
    bar.close()
    return best_theta.copy(), hist
