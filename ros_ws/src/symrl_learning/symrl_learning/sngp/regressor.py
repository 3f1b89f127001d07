"""SNGPRegressor: SNGP symbolic regression as a scikit-learn estimator.

Defaults are the paper's Table I (population 500, 30 000 generations, depth 7,
10 features) with the authors' epoch scheme (30 epochs x 1000 generations, 2
climbs per epoch) and a 50-node head pool.

It is a scikit-learn regressor (``RegressorMixin``, ``BaseEstimator``): input
validation is scikit-learn's (``validate_data``: ``n_features_in_``, and
``feature_names_in_`` when fitted on a DataFrame), predicting before fitting
raises ``NotFittedError``, parameters are set in ``__init__`` only and never
changed by fitting, so ``clone``, ``Pipeline``, ``cross_val_score`` and
``GridSearchCV`` work on it, and ``check_estimator`` passes
(test_sngp_sklearn.py lists the two checks that cannot apply and why).

Warm start (symbolic value iteration): with ``warm_start=True`` a second
``fit`` continues from the current population. When X is the previous X
(compared exactly) the cached node outputs and the Gram matrix of the head
pool are kept and only the target-dependent parts are recomputed, so the fit
costs its generations and nothing else; with another X the kept population is
re-evaluated on it.
"""

from __future__ import annotations

import math

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted, validate_data

from .blas import single_threaded_blas
from .engine import SearchState, derived_random, run_epochs
from .expression import Const, Var, fold_constants
from .features import FeaturePool, normalized_weights
from .functions import HOPPER_SET, resolve_function_set
from .model import SymbolicExpression
from .population import Layout, Population


class _Weights:
    """Already-normalized weights (internal: skips re-normalizing)."""

    def __init__(self, w):
        self.w = w


ABSURD_RATIO = 1e8  # a feature contributing this many times the target's spread is absurd


class SNGPRegressor(RegressorMixin, BaseEstimator):
    """Single Node Genetic Programming symbolic regression (Kubalik et al.).

    Parameters
    ----------
    population_size : nodes in the population array (all kinds together).
    n_generations : generations per climb in total; run as epochs of ``epoch_length``.
    epoch_length : generations per epoch.
    n_climbs : independent climbs started from the best population in each
        epoch; the best goes on. They run one after another in this process
        (each costs its generations), so the result does not depend on the machine.
    max_depth : depth limit of every node (a terminal has depth 1).
    n_features : at most this many evolved features in the model.
    n_head : head nodes, the pool features are picked from.
    n_constants, n_transformed : constant nodes and transformed-variable nodes.
    function_set : names from functions.py, e.g. ``("*", "+", "-", "sin", "cos", "sign")``.
    linear_terms : the raw inputs are always regressors of the model (besides the features).
    const_sigma : standard deviation of the Gaussian mutation of constants.
    ltv_iterations : local-search steps on transformed variables after each climb.
    early_stop_epochs : stop after this many epochs without improvement (None: never).
    tol : relative residual variance under which a feature counts as dependent.
    min_gain : share of the target variance (after the linear terms) a feature must explain.
    random_state : int, RandomState or None (drawn at fit time; ``seed_`` records the seed used).
    warm_start : a later ``fit`` continues from the population of the last one.
    variable_names : names of the input columns in the expression's ``variables_``
        (default: ``feature_names_in_`` of a DataFrame, else x0..x{n-1}).

    Fitted attributes: ``model_`` (the expression as data), ``expression_``,
    ``features_``, ``coef_``, ``intercept_``, ``complexity_``, ``variables_``,
    ``train_rmse_``, ``condition_`` (``SymbolicExpression.condition`` on the training rows), ``seed_``,
    ``n_generations_done_``, ``n_epochs_done_``, ``n_features_in_`` (and ``feature_names_in_``).
    """

    def __init__(self, population_size=500, n_generations=30000, epoch_length=1000, n_climbs=2,
                 max_depth=7, n_features=10, n_head=50, n_constants=10, n_transformed=10,
                 function_set=HOPPER_SET, linear_terms=True, const_sigma=0.3, ltv_iterations=100,
                 early_stop_epochs=None, tol=1e-10, min_gain=1e-12, random_state=None, warm_start=False,
                 variable_names=None):
        self.population_size = population_size
        self.n_generations = n_generations
        self.epoch_length = epoch_length
        self.n_climbs = n_climbs
        self.max_depth = max_depth
        self.n_features = n_features
        self.n_head = n_head
        self.n_constants = n_constants
        self.n_transformed = n_transformed
        self.function_set = function_set
        self.linear_terms = linear_terms
        self.const_sigma = const_sigma
        self.ltv_iterations = ltv_iterations
        self.early_stop_epochs = early_stop_epochs
        self.tol = tol
        self.min_gain = min_gain
        self.random_state = random_state
        self.warm_start = warm_start
        self.variable_names = variable_names

    # --------------------------------------------------------------- fitting

    def _seed(self) -> int:
        if isinstance(self.random_state, (int, np.integer)) and not isinstance(self.random_state, bool):
            return int(self.random_state)
        if self.random_state is None:
            return int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> 1)
        return int(check_random_state(self.random_state).randint(0, 2**31 - 1))

    def _epoch_plan(self) -> list[tuple[int, int]]:
        """(number of epochs, epoch length) blocks covering n_generations per climb."""
        if int(self.n_generations) < 0 or int(self.epoch_length) < 1:
            raise ValueError(f"n_generations must be >= 0 and epoch_length >= 1, got {self.n_generations} "
                             f"and {self.epoch_length}")
        full, rest = divmod(int(self.n_generations), int(self.epoch_length))
        plan = [(full, int(self.epoch_length))] if full else []
        return plan + ([(1, rest)] if rest else [])

    def _new_state(self, X, y, w, seed) -> SearchState:
        functions = resolve_function_set(self.function_set)
        layout = Layout.for_size(int(self.population_size), X.shape[1], int(self.n_head),
                                 int(self.n_constants), int(self.n_transformed))
        pop = Population(layout, functions, int(self.max_depth), X, derived_random(seed, 0))
        return SearchState(pop, self._new_pool(X, y, w))

    def _new_pool(self, X, y, w) -> FeaturePool:
        return FeaturePool(X, y, w, int(self.n_head), int(self.n_features), bool(self.linear_terms),
                           float(self.tol), float(self.min_gain))

    def fit(self, X, y, sample_weight=None, callback=None) -> "SNGPRegressor":
        """Evolve a model of y from X (n x n_vars); ``callback(state)`` after each epoch."""
        X, y = validate_data(self, X, y, y_numeric=True, dtype=np.float64, order="C", ensure_min_samples=2)
        y = np.asarray(y, dtype=float)
        w = normalized_weights(X.shape[0], sample_weight)
        self._epoch_plan()  # refuse a bad budget before any work
        with single_threaded_blas():
            return self._fit(X, y, w, callback)

    def _fit(self, X, y, w, callback) -> "SNGPRegressor":
        state = getattr(self, "_state", None) if self.warm_start else None
        if state is not None and state.pop.X is not None and state.pop.layout.n_vars == X.shape[1]:
            seed = self.seed_
            same_X = state.pop.X.shape == X.shape and np.array_equal(state.pop.X, X)
            if same_X and np.array_equal(state.pool.w, w):
                state.pool.set_target(y)
                state.rss, state.chosen = state.pool.select()
            else:
                if not same_X:
                    state.pop.set_data(X)
                state.pool = self._new_pool(X, y, w)
                state.rebuild_pool()
        else:
            seed = self._seed()
            state = self._new_state(X, y, w, seed)
            state.rebuild_pool()
        self.seed_ = seed
        for n_epochs, length in self._epoch_plan():
            state = run_epochs(state, self.seed_, n_epochs, length, int(self.n_climbs),
                               float(self.const_sigma), int(self.ltv_iterations),
                               self.early_stop_epochs, callback)
        self._state = state
        self._extract(state, X, y, w)
        return self

    # ------------------------------------------------------------ extraction

    def _names(self, n_vars) -> tuple[str, ...]:
        if self.variable_names is None:
            given = getattr(self, "feature_names_in_", None)
            return tuple(str(v) for v in given) if given is not None else tuple(f"x{i}" for i in range(n_vars))
        names = tuple(str(v) for v in self.variable_names)
        if len(names) != n_vars:
            raise ValueError(f"variable_names has {len(names)} names for {n_vars} inputs")
        return names

    def model_of(self, state: SearchState, X, y, sample_weight=None) -> SymbolicExpression:
        """The model a search state stands for: exact least squares on its extracted features.

        Usable from a ``fit`` callback to follow progress (costs one small solve).
        """
        w = normalized_weights(X.shape[0], sample_weight) if not isinstance(sample_weight, _Weights) else sample_weight.w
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
        return _least_squares(nodes, n_linear, X, y, w, self._names(X.shape[1]))

    def _extract(self, state: SearchState, X, y, w):
        model = self.model_of(state, X, y, _Weights(w))
        self._set_fitted(model)
        resid = model.predict(X) - y
        self.train_rmse_ = float(math.sqrt(float(w @ (resid * resid))))
        self.condition_ = model.condition(X, w)
        self.n_generations_done_ = state.generations_done
        self.n_epochs_done_ = state.epochs_done

    def _set_fitted(self, model: SymbolicExpression):
        self.model_ = model
        self.expression_ = model.text()
        self.features_ = model.feature_texts
        self.coef_ = np.array(model.coef, dtype=float)
        self.intercept_ = float(model.intercept)
        self.complexity_ = model.complexity
        self.n_features_in_ = model.n_vars
        self.variables_ = list(model.variables)

    # ------------------------------------------------------------- using it

    def predict(self, X) -> np.ndarray:
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64, order="C")
        return self.model_.predict(X)

    def to_sympy(self, symbols=None):
        """The model as a sympy expression (readable symbols from ``variables_``)."""
        check_is_fitted(self)
        return self.model_.to_sympy(symbols)

    def to_latex(self, **kwargs) -> str:
        import sympy

        return sympy.latex(self.to_sympy(), **kwargs)

    def to_dict(self) -> dict:
        """The fitted model as JSON-ready data (see model.py for the fields)."""
        check_is_fitted(self)
        return self.model_.to_dict()

    @classmethod
    def from_dict(cls, d, **params) -> "SNGPRegressor":
        """A predicting (not warm-startable) estimator from ``to_dict`` data.

        Raises ModelDictError (a ValueError) naming the malformed field.
        """
        model = SymbolicExpression.from_dict(d)
        est = cls(**{"variable_names": list(model.variables), **params})
        est._set_fitted(model)
        return est

    def drop_state(self) -> "SNGPRegressor":
        """Forget the population (frees its cached outputs; refit no longer possible)."""
        self._state = None
        return self


def _least_squares(nodes, n_linear, X, y, w, names) -> SymbolicExpression:
    """Weighted least squares of y on [1, features], dropping unusable evolved features."""
    nodes = list(nodes)
    sw = np.sqrt(w)
    ys = sw * y
    y_spread = math.sqrt(float(w @ (y - w @ y) ** 2)) or 1.0
    while True:
        probe = SymbolicExpression(tuple(nodes), (0.0,) * len(nodes), 0.0, names)
        cols = [np.ones(X.shape[0])] + probe.feature_matrix(X)
        M = np.column_stack(cols) * sw[:, None]
        norms = np.linalg.norm(M, axis=0)
        norms[norms == 0] = 1.0
        sol, *_ = np.linalg.lstsq(M / norms, ys, rcond=None)
        beta = sol / norms
        spread = [math.sqrt(float(w @ (c - w @ c) ** 2)) for c in cols[1:]]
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
        beta[0] = float(w @ y)
    return SymbolicExpression(tuple(nodes), tuple(float(b) for b in beta[1:]), float(beta[0]), names)
