"""Model learners beside SNGP: each fits one output's one-step map as a SymbolicExpression. No ROS.

``model.method`` in the learn config picks one:

- ``sngp`` (the default): the paper's genetic programming, ``sngp.fit_runs``;
- ``least_squares``: ordinary least squares on a fixed library (basis.py);
- ``sindy``: PySINDy's sequentially thresholded least squares (STLSQ) on the
  same library, its threshold chosen on the validation rows;
- ``operon``, where pyoperon is installed: Operon's tree search for
  ``model.operon_seconds``, its tree's terms refitted by least squares (operon.py).

An output with ``model.bounds`` (the hopper's foot at the ground) gets, from
whichever learner, the learner's features with their coefficients refitted
inside a clip (bounded.py).

The library is every monomial of the model's input columns up to
``model.degree``, plus each unary function of ``model.functions`` applied to
each column (``sin(x0)``, ``sign(x2)``, ...): the function set the config
gives SNGP, so the three learners search comparable spaces; then the terms of
``model.features``, written in the columns' names, for what no column alone
holds (Coulomb friction: ``sign(alpha[k] - alpha[k-1])``). Whatever the
learner, the result is a SymbolicExpression (intercept + coef . features), so
``model.json``, value iteration, selection and the policy node take it as they
take SNGP's, and loading it never executes code.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from symrl_learning.learners import bounded, least_squares, operon, sindy
from symrl_learning.learners.basis import library, named_features
from symrl_learning.learners.bounded import BoundsError
from symrl_learning.learners.operon import LearnerUnavailable

METHODS = ("sngp", "least_squares", "sindy", "operon")
BASIS_METHODS = {"least_squares": least_squares.fit, "sindy": sindy.fit}

__all__ = ["METHODS", "BasisFit", "BoundsError", "Fold", "LearnerUnavailable", "fit_basis_model"]


@dataclass(frozen=True)
class Fold:
    """Rows one output is fitted or validated on: inputs, targets, row weights (None: equal)."""

    X: np.ndarray
    y: np.ndarray
    w: np.ndarray | None = None

    @classmethod
    def of(cls, X, y, w=None) -> "Fold":
        return cls(np.asarray(X, float), np.asarray(y, float), w)


@dataclass(frozen=True)
class BasisFit:
    """A learner's fit of one output."""

    expr: object  # SymbolicExpression
    train_rmse: float
    val_rmse: float
    seconds: float


def fit_basis_model(method: str, train: Fold, val: Fold, variables, functions, degree: int = 2, *,
                    seconds: float = 60.0, seed: int = 0, bounds=None, extra=()) -> BasisFit:
    """One output's fit by a learner other than SNGP.

    ``degree``: the library's (least squares, SINDy); ``seconds`` and ``seed``: Operon's budget and seed;
    ``bounds``: (low, high) of a bounded output (bounded.py), either None for no bound on that side;
    ``extra``: terms added to the library, in the names of ``variables`` (least squares, SINDy)."""
    if method not in METHODS[1:]:
        raise ValueError(f"model.method {method!r}: the learners besides sngp are {list(METHODS[1:])}")
    from symrl_learning.sngp.runs import rmse

    t0 = time.perf_counter()
    if method == "operon":
        expr = operon.fit(train.X, train.y, tuple(variables), functions, seconds, seed, train.w)
    else:
        features = library(len(variables), degree, functions) + named_features(extra, variables)
        expr = BASIS_METHODS[method](features, train.X, train.y, val.X, val.y, tuple(variables), train.w, val.w)
    if bounds is not None:
        expr = bounded.refit(expr, train.X, train.y, bounds, train.w)
    elapsed = time.perf_counter() - t0
    return BasisFit(expr, rmse(expr.predict(train.X), train.y, train.w), rmse(expr.predict(val.X), val.y, val.w),
                    elapsed)
