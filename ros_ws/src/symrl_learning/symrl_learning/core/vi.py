"""Symbolic value iteration (section II of the paper). No ROS.

For every sample xi_i of the data set and every action u_j in U, the symbolic
process model gives y_{k+1} = f(xi_i, u_j) and the next regressor xi'_ij
(the lags shifted, f and u_j inserted); the reward is rho(xi_i, u_j, f).
Iteration j then computes the Bellman targets with V_{j-1} frozen,

    T_i = max_j [ rho_ij + gamma V_{j-1}(xi'_ij) ],

and fits V_j to them by symbolic regression, warm-started from the previous
iteration's population (as the authors' V-iteration solver does). V_0 = 0,
or a V handed in: the live policy's (relearning), or one fitted to a baseline
controller's returns (``controller_returns``: value.start baseline).
Every V-function is handed on as it is made, so selection can simulate each of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np

from symrl_learning.core.narx import NarxLayout
from symrl_learning.core.policy import q_value, transition
from symrl_learning.core.reward import BoundReward


@dataclass
class ZeroValue:
    """V_0: the value function that is 0 everywhere."""

    def predict(self, X):
        return np.zeros(len(X))

    def to_dict(self):
        return {"kind": "zero"}


@dataclass
class Transitions:
    """Next regressors and rewards of every (sample, action) pair."""

    xi: np.ndarray  # (n, d) the samples
    xi_next: np.ndarray  # (n * m, d), action-major within each sample
    rewards: np.ndarray  # (n, m)


def transitions(model, layout: NarxLayout, xi: np.ndarray, actions, reward: BoundReward) -> Transitions:
    """Apply the model to every sample under every action (computed once)."""
    xi = np.asarray(xi, dtype=float)
    actions = np.asarray(actions, dtype=float)
    n, m = len(xi), len(actions)
    y_next, xi_next, rewards = transition(layout, model, reward, np.repeat(xi, m, axis=0), np.tile(actions, n))
    if not np.all(np.isfinite(y_next)):
        bad = int(np.count_nonzero(~np.isfinite(y_next).all(axis=1)))
        raise FloatingPointError(f"process model gives non-finite predictions for {bad} sample-action pairs")
    return Transitions(xi, xi_next, rewards.reshape(n, m))


def bellman_targets(tr: Transitions, v_next: np.ndarray, gamma: float) -> np.ndarray:
    """max_u [rho + gamma V(xi')] per sample, with V's values at xi' given (n*m,)."""
    return q_value(tr.rewards, np.asarray(v_next, dtype=float).reshape(tr.rewards.shape), gamma).max(axis=1)


def value_bounds(tr: Transitions, gamma: float) -> tuple[float, float]:
    """Bounds every return lies in: [min rho, max rho] / (1 - gamma) over the data."""
    scale = 1.0 / (1.0 - gamma) if gamma < 1.0 else float(len(tr.xi))
    return float(tr.rewards.min()) * scale, float(tr.rewards.max()) * scale


def return_horizon(gamma: float, tail: float = 0.01, most: int = 100_000) -> int:
    """Steps after which a discounted return has lost all but ``tail`` of its weight: gamma^n <= tail."""
    if not 0.0 < gamma < 1.0:
        return most
    return min(most, int(np.ceil(np.log(tail) / np.log(gamma))))


def controller_returns(model, layout: NarxLayout, reward: BoundReward, controller: Callable[[np.ndarray], np.ndarray],
                       xi: np.ndarray, gamma: float, n_steps: int) -> np.ndarray:
    """The discounted return sum_k gamma^k rho_k of ``controller`` (regressor rows -> inputs) on the model,
    from each row of xi, over n_steps steps: the value of that controller at the rows (a Monte Carlo
    evaluation, exact on a deterministic model up to the truncation)."""
    x = np.array(xi, dtype=float)
    g = np.zeros(len(x))
    weight = 1.0
    for k in range(n_steps):
        u = np.asarray(controller(x), dtype=float)
        y_next, x_next, r = transition(layout, model, reward, x, u)
        g += weight * r
        weight *= gamma
        x = x_next
    bad = ~np.isfinite(g)
    if bad.any():
        raise FloatingPointError(f"the process model gives non-finite returns under the controller from "
                                 f"{int(bad.sum())} of {len(g)} rows")
    return g


def value_iteration(
    tr: Transitions,
    gamma: float,
    n_iterations: int,
    fit_next: Callable[[np.ndarray, np.ndarray, int], object],
    clip: bool = True,
    v_start=None,
) -> Iterator[tuple[int, object, float]]:
    """Yields (j, V_j, Bellman RMSE of the fit) for j = 0 .. n_iterations (V_0 = 0, RMSE nan).

    ``v_start``: V_0 instead of 0 (a warm start: relearning beside a live policy
    starts from the V it runs).

    ``fit_next(xi, targets, j)`` returns the fitted V_j (an object with
    ``.predict``); it is called with the same xi each time, so a symbolic
    regressor can warm-start from its last population. A generator, so the
    caller keeps of each V_j only what it needs (selection: its score and its
    expression), and memory does not grow with the iterations.

    ``clip``: V_{j-1} at the next regressors is clipped to ``value_bounds``
    before it enters the targets. A symbolic V extrapolates freely where the
    next regressors leave the data; an overestimate there is then picked by
    the max and grows iteration after iteration. No return can lie outside the
    bounds, so the clip removes only what cannot be true.
    """
    lo, hi = value_bounds(tr, gamma) if clip else (-np.inf, np.inf)
    if v_start is None:  # V_0 = 0 exactly (not clipped: the paper's start)
        yield 0, ZeroValue(), float("nan")
        v_at_next = np.zeros(len(tr.xi_next))
    else:
        yield 0, v_start, float("nan")
        v_at_next = _at_next(v_start, tr, lo, hi, tr.rewards.max(axis=1))
    for j in range(1, n_iterations + 1):
        targets = bellman_targets(tr, v_at_next, gamma)
        v = fit_next(tr.xi, targets, j)
        fitted = np.asarray(v.predict(tr.xi), dtype=float)
        v_at_next = _at_next(v, tr, lo, hi, targets)
        yield j, v, float(np.sqrt(np.mean((fitted - targets) ** 2)))


def _at_next(v, tr: Transitions, lo: float, hi: float, targets: np.ndarray) -> np.ndarray:
    """V at the next regressors, clipped to the bounds; where it is not finite, the lowest target."""
    v_at_next = np.asarray(v.predict(tr.xi_next), dtype=float)
    if not np.all(np.isfinite(v_at_next)):
        # A V that blows up off the data would poison every later target.
        v_at_next = np.where(np.isfinite(v_at_next), v_at_next, np.nanmin(targets))
    return np.clip(v_at_next, lo, hi)
