"""SNGP: Single Node Genetic Programming symbolic regression (pure numpy, no ROS).

    from symrl_learning.sngp import SNGPRegressor, fit_runs
    model = SNGPRegressor(function_set=("*", "+", "-", "sin", "cos", "sign"), random_state=1)
    model.fit(X, y).predict(X)                   # a scikit-learn regressor
    model.expression_, model.features_, model.coef_, model.intercept_, model.complexity_
    SNGPRegressor(warm_start=True, ...)          # each fit continues from the last population
    runs = fit_runs(Xt, yt, Xv, yv, n_runs=30, seed=0, n_jobs=2, progress=callback, **params)
    runs.best, runs.best_val_rmse, runs.median_val_rmse, runs.run_rmses

Modules: kernels (arithmetic in a fixed order: the same bits on every machine), functions (the function set), expression (trees, text, whitelisting
parser, evaluator), population (node array, lazy incremental evaluation,
mutation with undo), features (projected Gram pool, greedy feature selection),
engine (hill climbing in epochs), model (a fitted expression as data),
search (the search on checked arrays, without scikit-learn), regressor (the
estimator: scikit-learn's checks and fitted attributes around a search), runs
(multi-run fitting).

The estimator and the multi-run fitting load on first use: they bring in
scikit-learn (about 1.2 s of imports here, and 86 MB), which a process that
only loads and evaluates fitted expressions (the policy node, evaluate) never
needs, nor a worker of learn (it searches with search.Search).
"""

import importlib

from . import kernels  # noqa: F401 (first: it keeps numba from vectorising sin and cos with SVML, see there)
from .expression import ExpressionError, parse, to_text
from .functions import ARM_SET, FUNCTIONS, HOPPER_SET, resolve_function_set
from .model import ModelDictError, SymbolicExpression

_LAZY = {"SNGPRegressor": "regressor", "RunsResult": "runs", "fit_runs": "runs", "rmse": "runs",
         "run_seeds": "runs", "select_best": "runs"}


def __getattr__(name):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "ARM_SET",
    "ExpressionError",
    "FUNCTIONS",
    "HOPPER_SET",
    "ModelDictError",
    "RunsResult",
    "SNGPRegressor",
    "SymbolicExpression",
    "fit_runs",
    "parse",
    "resolve_function_set",
    "rmse",
    "run_seeds",
    "select_best",
    "to_text",
]
