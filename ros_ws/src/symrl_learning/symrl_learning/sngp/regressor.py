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

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted, validate_data

from .engine import SearchState
from .features import normalized_weights
from .model import SymbolicExpression
from .search import Search, weighted_rmse

_D = Search()  # the defaults, written once (search.py)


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
    max_cancellation : None (default), or a bound on how far the terms may cancel
        (``search.cancellation``): past it, the top layer is the least-penalty ridge fit that stays
        under it, so the model does not amplify an error in its inputs that much (1e4:
        ``search.DEFAULT_MAX_CANCELLATION``, a learn config's process model's default; 1e3:
        ``search.MAX_CANCELLATION``).
    random_state : int, RandomState or None (drawn at fit time; ``seed_`` records the seed used).
    warm_start : a later ``fit`` continues from the population of the last one.
    variable_names : names of the input columns in the expression's ``variables_``
        (default: ``feature_names_in_`` of a DataFrame, else x0..x{n-1}).

    Fitted attributes: ``model_`` (the expression as data), ``expression_``,
    ``features_``, ``coef_``, ``intercept_``, ``complexity_``, ``variables_``,
    ``train_rmse_``, ``condition_`` (``SymbolicExpression.condition`` on the training rows), ``seed_``,
    ``n_generations_done_``, ``n_epochs_done_``, ``n_features_in_`` (and ``feature_names_in_``).
    """

    def __init__(self, population_size=_D.population_size, n_generations=_D.n_generations,
                 epoch_length=_D.epoch_length, n_climbs=_D.n_climbs, max_depth=_D.max_depth,
                 n_features=_D.n_features, n_head=_D.n_head, n_constants=_D.n_constants,
                 n_transformed=_D.n_transformed, function_set=_D.function_set, linear_terms=_D.linear_terms,
                 const_sigma=_D.const_sigma, ltv_iterations=_D.ltv_iterations,
                 early_stop_epochs=_D.early_stop_epochs, tol=_D.tol, min_gain=_D.min_gain,
                 max_cancellation=_D.max_cancellation, random_state=None, warm_start=False, variable_names=None):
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
        self.max_cancellation = max_cancellation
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

    def search(self) -> Search:
        """The search these parameters describe (search.py)."""
        return Search(**{name: getattr(self, name) for name in Search.names()})

    def fit(self, X, y, sample_weight=None, callback=None) -> "SNGPRegressor":
        """Evolve a model of y from X (n x n_vars); ``callback(state)`` after each epoch."""
        X, y = validate_data(self, X, y, y_numeric=True, dtype=np.float64, order="C", ensure_min_samples=2)
        y = np.asarray(y, dtype=float)
        w = normalized_weights(X.shape[0], sample_weight)
        search = self.search()
        search.epoch_plan()  # refuse a bad budget before any work
        state = getattr(self, "_state", None) if self.warm_start else None
        if state is not None and state.pop.X is not None and state.pop.layout.n_vars == X.shape[1]:
            seed = self.seed_
        else:
            seed, state = self._seed(), None
        state, model = search.fit(X, y, w, seed, self.variable_names_for(X.shape[1]), state, callback)
        return self.adopt(model, seed, X, y, w, (state.generations_done, state.epochs_done), state)

    def adopt(self, model: SymbolicExpression, seed: int, X, y, w, done: tuple[int, int],
              state: SearchState | None = None) -> "SNGPRegressor":
        """Take on the result of a search of y on X (weights w summing to 1) as ``fit`` does, for
        a search run elsewhere (fit_runs' workers, which do not import scikit-learn).
        ``done``: (generations, epochs) the search ran; ``state``: its population, for a warm start."""
        self.seed_ = seed
        self._state = state
        self._set_fitted(model)
        self.train_rmse_ = weighted_rmse(model, X, y, w)
        self.condition_ = model.condition(X, w)
        self.n_generations_done_, self.n_epochs_done_ = done
        return self

    # ------------------------------------------------------------ extraction

    def variable_names_for(self, n_vars) -> tuple[str, ...]:
        """The names of n_vars input columns: ``variable_names``, else those of the DataFrame fitted on, else x0.."""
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
        w = normalized_weights(X.shape[0], sample_weight)
        return self.search().model_of(state, X, y, w, self.variable_names_for(X.shape[1]))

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

