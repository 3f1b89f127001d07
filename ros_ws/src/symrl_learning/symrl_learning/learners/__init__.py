"""Model learners beside SNGP: each fits one output's one-step map as a SymbolicExpression. No ROS.

``model.method`` in the learn config picks one:

- ``sngp`` (the default): the paper's genetic programming, ``sngp.fit_runs``;
- ``least_squares``: ordinary least squares on a fixed library (basis.py);
- ``sindy``: PySINDy's sequentially thresholded least squares (STLSQ) on the
  same library, its threshold chosen on the validation rows.

The library is every monomial of the model's input columns up to
``model.degree``, plus each unary function of ``model.functions`` applied to
each column (``sin(x0)``, ``sign(x2)``, ...): the function set the config
gives SNGP, so the three learners search comparable spaces. Whatever the
learner, the result is a SymbolicExpression (intercept + coef . features), so
``model.json``, value iteration, selection and the policy node take it as they
take SNGP's, and loading it never executes code.
"""

from __future__ import annotations

import time

import numpy as np

from symrl_learning.learners import least_squares, sindy
from symrl_learning.learners.basis import library

METHODS = ("sngp", "least_squares", "sindy")
BASIS_METHODS = {"least_squares": least_squares.fit, "sindy": sindy.fit}


def fit_basis_model(method: str, X_train, y_train, X_val, y_val, variables, functions, degree: int,
                    w_train=None, w_val=None) -> tuple:
    """(SymbolicExpression, train RMSE, validation RMSE, seconds) of a library learner."""
    if method not in BASIS_METHODS:
        raise ValueError(f"model.method {method!r}: the library learners are {sorted(BASIS_METHODS)}")
    from symrl_learning.sngp.runs import rmse

    t0 = time.perf_counter()
    features = library(len(variables), degree, functions)
    expr = BASIS_METHODS[method](features, np.asarray(X_train, float), np.asarray(y_train, float),
                                 np.asarray(X_val, float), np.asarray(y_val, float), tuple(variables), w_train, w_val)
    seconds = time.perf_counter() - t0
    return (expr, rmse(expr.predict(X_train), y_train, w_train), rmse(expr.predict(X_val), y_val, w_val), seconds)
