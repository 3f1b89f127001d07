"""SINDy: sparse regression on the library (basis.py) with PySINDy's STLSQ optimiser. No ROS.

PySINDy's own ``SINDy`` class wants a state that its discrete-time model
steps forward whole; a NARX row's regressors are lags, not a state, so the
library matrix is built here (the same features SNGP's files hold) and only
the optimiser, where the method lives, is PySINDy's. The threshold is swept
as PySINDy's documentation advises and chosen on the validation rows; the
features it zeroes are dropped from the expression.
"""

from __future__ import annotations

import math

import numpy as np

from symrl_learning.learners.basis import basis_matrix
from symrl_learning.learners.least_squares import weighted_design
from symrl_learning.sngp.model import SymbolicExpression

THRESHOLDS = (0.0, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1)


def stlsq(B, y, threshold, w=None) -> tuple[float, np.ndarray]:
    """(intercept, coef) of PySINDy's STLSQ on the columns of B (and a constant)."""
    import pysindy as ps

    A, y = weighted_design(B, y, w)
    # normalize_columns: the threshold applies to columns of unit norm, not to raw coefficients
    # whose scale the units decide. alpha: the ridge term PySINDy adds, kept negligible.
    opt = ps.STLSQ(threshold=threshold, alpha=1e-12, normalize_columns=True, max_iter=50)
    opt.fit(A, y)
    coef = np.asarray(opt.coef_, dtype=float).ravel()
    return float(coef[0]), coef[1:]


def fit(features, X_train, y_train, X_val, y_val, variables, w_train=None, w_val=None) -> SymbolicExpression:
    from symrl_learning.sngp.runs import rmse

    Bt, Bv = basis_matrix(features, X_train), basis_matrix(features, X_val)
    best = (math.inf, None)
    for threshold in THRESHOLDS:
        intercept, coef = stlsq(Bt, y_train, threshold, w_train)
        err = rmse(intercept + Bv @ coef, y_val, w_val)
        if err < best[0]:
            best = (err, (intercept, coef))
    if best[1] is None:
        raise ValueError("sindy: no threshold gave a finite validation error")
    intercept, coef = best[1]
    keep = [i for i, c in enumerate(coef) if c != 0.0]
    return SymbolicExpression(tuple(features[i] for i in keep), tuple(float(coef[i]) for i in keep), intercept,
                              variables)
