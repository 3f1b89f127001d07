"""SNGP: Single Node Genetic Programming symbolic regression (pure numpy, no ROS).

    from symrl_learning.sngp import SNGPRegressor, fit_runs
    model = SNGPRegressor(function_set=("*", "+", "-", "sin", "cos", "sign"), random_state=1)
    model.fit(X, y).predict(X)
    model.expression_, model.features_, model.coef_, model.intercept_, model.complexity_
    model.refit(y_new, n_generations=500)        # warm start on the same X
    runs = fit_runs(Xt, yt, Xv, yv, n_runs=30, seed=0, n_jobs=2, progress=True, **params)
    runs.best, runs.best_val_rmse, runs.median_val_rmse, runs.run_rmses

Modules: functions (the function set), expression (trees, text, whitelisting
parser, evaluator), population (node array, lazy incremental evaluation,
mutation with undo), features (projected Gram pool, greedy feature selection),
engine (hill climbing in epochs), model (a fitted expression as data),
regressor (the estimator), runs (multi-run fitting).
"""

from .expression import ExpressionError, parse, to_text
from .functions import ARM_SET, FUNCTIONS, HOPPER_SET, resolve_function_set
from .model import ModelDictError, SymbolicExpression
from .regressor import SNGPRegressor
from .runs import RunsResult, fit_runs, rmse, run_seeds, select_best, worker_pool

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
    "worker_pool",
    "parse",
    "resolve_function_set",
    "rmse",
    "run_seeds",
    "select_best",
    "to_text",
]
