"""SNGP's search on arrays that are already checked, without scikit-learn.

``Search`` holds the search's settings (the paper's Table I by default, the
authors' epoch scheme, a 50-node head pool) and turns data into a
``SymbolicExpression``: a fresh population, or one carried on from the last fit
(warm start). ``SNGPRegressor`` is the scikit-learn face of it (input checks,
fitted attributes); the workers of learn (the model runs, value iteration) use
it directly.

Why apart: scikit-learn's import brings scipy.stats and, where it is installed,
pandas: 86 MB of a worker's memory here (numpy and scipy.linalg 52 MB, with
scikit-learn's base and validation 138 MB), which a worker that only searches
never uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from . import kernels
from .blas import single_threaded_blas
from .engine import SearchState, derived_random, run_epochs
from .expression import Const, Var, fold_constants
from .features import FeaturePool
from .functions import HOPPER_SET, resolve_function_set
from .model import SymbolicExpression
from .population import Layout, Population

ABSURD_RATIO = 1e8  # a feature contributing this many times the target's spread is absurd
# Bounds for Search.max_cancellation: terms whose spreads add up to this many times the spread of
# what they predict together cancel, and an error in one of them (the closed loop leaving the data)
# comes out amplified about that much. The arm's lags (1.88 alpha[k] - 0.88 alpha[k-1]) cancel about
# 3-fold; the near-collinear pairs seen (+-2.76e4 on two lags) some 1e4-fold. A learn config's process
# model has DEFAULT_MAX_CANCELLATION unless it says otherwise: it refuses that scale and left the arm's
# and the hopper's models as they were. The estimator itself has none by default: on the LQR value
# iteration of test_vi.py a bound of 1e4 left V 0.82 off (docs/design/conditioning.md).
# MAX_CANCELLATION is the tighter bound the swing-up's V-functions use.
DEFAULT_MAX_CANCELLATION = 1e4
MAX_CANCELLATION = 1e3


@dataclass(frozen=True)
class Search:
    """The search's settings (SNGPRegressor documents each)."""

    population_size: int = 500
    n_generations: int = 30000
    epoch_length: int = 1000
    n_climbs: int = 2
    max_depth: int = 7
    n_features: int = 10
    n_head: int = 50
    n_constants: int = 10
    n_transformed: int = 10
    function_set: tuple = HOPPER_SET
    linear_terms: bool = True
    const_sigma: float = 0.3
    ltv_iterations: int = 100
    early_stop_epochs: int | None = None
    tol: float = 1e-10
    min_gain: float = 1e-12
    max_cancellation: float | None = None

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def epoch_plan(self) -> list[tuple[int, int]]:
        """(number of epochs, epoch length) blocks covering n_generations per climb; ValueError if unusable."""
        if int(self.n_generations) < 0 or int(self.epoch_length) < 1:
            raise ValueError(f"n_generations must be >= 0 and epoch_length >= 1, got {self.n_generations} "
                             f"and {self.epoch_length}")
        full, rest = divmod(int(self.n_generations), int(self.epoch_length))
        plan = [(full, int(self.epoch_length))] if full else []
        return plan + ([(1, rest)] if rest else [])

    def fit(self, X, y, w, seed: int, names, state: SearchState | None = None, callback=None):
        """(state, model): the search of y on X (float64, C order) with weights w (summing to 1).

        ``state``: the last fit's, to continue from (warm start); None starts afresh.
        When X is the previous X (compared exactly) the cached node outputs and the
        Gram matrix of the head pool are kept and only the target-dependent parts are
        recomputed; with another X the kept population is re-evaluated on it.
        ``callback(state)`` after each epoch."""
        plan = self.epoch_plan()
        with single_threaded_blas():
            if state is not None and state.pop.X is not None and state.pop.layout.n_vars == X.shape[1]:
                same_X = state.pop.X.shape == X.shape and np.array_equal(state.pop.X, X)
                if same_X and state.pool is not None and np.array_equal(state.pool.w, w):
                    state.pool.set_target(y)
                    state.rss, state.chosen = state.pool.select()
                else:
                    if not same_X:
                        state.pop.set_data(X)
                    state.pool = self._new_pool(X, y, w)
                    state.rebuild_pool()
            else:
                layout = Layout.for_size(int(self.population_size), X.shape[1], int(self.n_head),
                                         int(self.n_constants), int(self.n_transformed))
                pop = Population(layout, resolve_function_set(self.function_set), int(self.max_depth), X,
                                 derived_random(seed, 0))
                state = SearchState(pop, self._new_pool(X, y, w))
                state.rebuild_pool()
            for n_epochs, length in plan:
                state = run_epochs(state, seed, n_epochs, length, int(self.n_climbs), float(self.const_sigma),
                                   int(self.ltv_iterations), self.early_stop_epochs, callback)
            return state, self.model_of(state, X, y, w, names)

    def _new_pool(self, X, y, w) -> FeaturePool:
        return FeaturePool(X, y, w, int(self.n_head), int(self.n_features), bool(self.linear_terms),
                           float(self.tol), float(self.min_gain))

    def model_of(self, state: SearchState, X, y, w, names) -> SymbolicExpression:
        """The model a search state stands for: exact least squares on its extracted features."""
        pop = state.pop
        memo: dict = {}
        nodes = [Var(j) for j in state.pool.linear_used] if self.linear_terms else []
        n_linear = len(nodes)
        seen = set(nodes)
        fold_memo: dict = {}
        for h in state.head_nodes():
            node = fold_constants(pop.to_expression(h, memo), fold_memo)
            if not isinstance(node, Const) and node not in seen:
                seen.add(node)
                nodes.append(node)
        return _least_squares(nodes, n_linear, X, y, w, tuple(names), self.max_cancellation)


def weighted_rmse(model: SymbolicExpression, X, y, w) -> float:
    """sqrt(sum w r^2) of the model's residuals (w sums to 1)."""
    resid = model.predict(X) - y
    return math.sqrt(kernels.dot(w, resid * resid))


def _least_squares(nodes, n_linear, X, y, w, names, max_cancellation: float | None = None) -> SymbolicExpression:
    """Weighted least squares of y on [1, features], dropping unusable evolved features; where the terms
    cancel more than ``max_cancellation``-fold (``cancellation``), the least-penalty ridge fit that does not."""
    nodes = list(nodes)
    sw = np.sqrt(w)
    ys = sw * y
    y_spread = _spread(y, w) or 1.0
    while True:
        probe = SymbolicExpression(tuple(nodes), (0.0,) * len(nodes), 0.0, names)
        cols = [np.ones(X.shape[0])] + probe.feature_matrix(X)
        M = np.column_stack(cols) * sw[:, None]
        beta = kernels.lstsq_unit_columns(M, ys)
        spread = [_spread(c, w) for c in cols[1:]]
        bad = [i for i, (b, s) in enumerate(zip(beta[1:], spread))
               if not math.isfinite(b) or abs(b) * s > ABSURD_RATIO * y_spread]
        bad = [i for i in bad if i >= n_linear] or bad
        if not bad or not nodes:
            break
        # Drop the worst evolved feature first; linear terms only if nothing else is wrong.
        worst = max(bad, key=lambda i: abs(beta[1 + i]) * spread[i] if math.isfinite(beta[1 + i]) else math.inf)
        del nodes[worst]
        n_linear -= worst < n_linear
    if not np.all(np.isfinite(beta)):
        beta = np.zeros_like(beta)
        beta[0] = kernels.dot(w, y)
    elif max_cancellation is not None and nodes and cancellation(beta[1:], cols[1:], w) > max_cancellation:
        beta = _bounded_ridge(cols[1:], y, w, max_cancellation)
    return SymbolicExpression(tuple(nodes), tuple(float(b) for b in beta[1:]), float(beta[0]), names)


def cancellation(coef, cols, w) -> float:
    """sum_i |c_i| spread(f_i) / spread(sum_i c_i f_i): how many times the terms' own spreads exceed
    their net effect's (1 for one term; inf when they cancel exactly on the rows)."""
    total = sum(np.asarray(c) * col for c, col in zip(coef, cols))
    own = sum(abs(float(c)) * _spread(col, w) for c, col in zip(coef, cols))
    net = _spread(total, w)
    return own / net if net > 0 else (math.inf if own > 0 else 1.0)


def _spread(v, w) -> float:
    """The weighted standard deviation of v (w sums to 1)."""
    v = np.asarray(v, dtype=float)
    return math.sqrt(max(kernels.dot(w, (v - kernels.dot(w, v)) ** 2), 0.0))


def _bounded_ridge(cols, y, w, bound: float) -> np.ndarray:
    """[intercept, coefficients] of the ridge fit with the least penalty whose terms cancel at most
    ``bound``-fold. On centred, unit-spread columns ridge shrinks the directions of small singular value,
    which is where coefficients cancel; the penalty is found by bisection on its logarithm."""
    sw = np.sqrt(w)
    means = [kernels.dot(w, c) for c in cols]
    scale = [_spread(c, w) or 1.0 for c in cols]
    Z = np.column_stack([sw * (c - m) / s for c, m, s in zip(cols, means, scale)])
    y_mean = kernels.dot(w, y)
    U, sv, Vt = kernels.svd(Z)
    uy = kernels.rows_dot(np.ascontiguousarray(U.T), sw * (y - y_mean))
    means_arr = np.array(means)

    def fit(lam):
        b = kernels.combine((sv / (sv**2 + lam) * uy).reshape(1, -1), Vt)[0] / np.array(scale)
        return np.concatenate([[y_mean - kernels.dot(b, means_arr)], b])

    lo, hi = -16.0, 2.0  # log10 of the penalty, relative to the largest singular value squared
    top = float(sv[0] ** 2) if len(sv) else 1.0
    beta = fit(top * 10**hi)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        trial = fit(top * 10**mid)
        if cancellation(trial[1:], cols, w) <= bound:
            hi, beta = mid, trial
        else:
            lo = mid
    return beta
