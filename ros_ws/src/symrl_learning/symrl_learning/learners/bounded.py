"""Outputs with a bound (``model.bounds``): contact and saturation in the model's own shape. No ROS.

Some outputs cannot pass a limit: the hopper's foot stops at the ground
(y2 >= 0), a sensor saturates. Their next value is a clipped smooth map,
y_{k+1} = clip(g(x_k), lo, hi), and no smooth model fits the samples at the
limit: measured on the hopper's 15 000-sample protocol (ny 2, nu 2), a cubic
least-squares fit of y2 reaches a validation RMSE of 1.0e-4 m, the same
cubic inside a clip 5.9e-8 m.

A learner chooses the features f (least squares: its library; SINDy: the terms
STLSQ keeps; SNGP and Operon: their features); ``fit`` then sets g = c0 +
c . f by minimising the squared error of the clipped prediction. That error is
piecewise quadratic in c (a row whose g lies beyond the limit it sits at costs
nothing and has no gradient), so it is solved as a nonlinear least-squares
problem by scipy's trust-region reflective solver from the plain least-squares
fit of the rows inside the limits, with the exact Jacobian: the design's row
where the clip is inactive, zero where it is active.

The result is one SymbolicExpression in the functions of the file format, so
loading it still executes no code:

- floor only:   lo + max0(g - lo)
- ceiling only: hi - max0(hi - g)
- both:         lo + max0(g - lo) - max0(g - hi)
"""

from __future__ import annotations

import numpy as np

from symrl_learning.learners.basis import basis_matrix
from symrl_learning.learners.least_squares import solve, weighted_design
from symrl_learning.sngp.expression import Call, Const, fold_constants
from symrl_learning.sngp.model import SymbolicExpression


class BoundsError(ValueError):
    """model.bounds cannot be fitted on these rows; the message says why."""


def clip(g, lo: float | None, hi: float | None):
    return np.clip(g, -np.inf if lo is None else lo, np.inf if hi is None else hi)


def strictly_inside(v: np.ndarray, lo: float | None, hi: float | None) -> np.ndarray:
    return (v > (-np.inf if lo is None else lo)) & (v < (np.inf if hi is None else hi))


def fit_coefficients(B: np.ndarray, y: np.ndarray, lo: float | None, hi: float | None,
                     w=None) -> tuple[float, np.ndarray]:
    """(intercept, coef) of g = intercept + B @ coef minimising the (weighted) squared error of clip(g)."""
    from scipy.optimize import least_squares

    inside = strictly_inside(y, lo, hi)
    if inside.sum() <= B.shape[1]:
        raise BoundsError(f"model.bounds: only {int(inside.sum())} rows lie strictly inside [{lo}, {hi}], fewer "
                         f"than the {B.shape[1] + 1} coefficients of the bounded model")
    w_in = None if w is None else np.asarray(w, dtype=float)[inside]
    intercept, coef = solve(B[inside], y[inside], w_in)
    A, ys = weighted_design(B, y, w)
    root = np.ones(len(y)) if w is None else np.sqrt(np.asarray(w, dtype=float))
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    A = A / scale  # columns of unit norm, as solve() does: the libraries are badly conditioned
    raw = weighted_design(B, y)[0] / scale  # the same columns, unweighted: g itself

    def residual(c):
        return root * clip(raw @ c, lo, hi) - ys

    def jacobian(c):  # the clip passes g's gradient where it is inactive, none where it holds g at a limit
        return A * strictly_inside(raw @ c, lo, hi)[:, None]

    start = np.concatenate([[intercept], coef]) * scale
    res = least_squares(residual, start, jac=jacobian, method="trf", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                        max_nfev=200 * (B.shape[1] + 1))
    c = res.x if np.all(np.isfinite(res.x)) else start
    c = c / scale
    return float(c[0]), c[1:]


def _linear(features, intercept: float, coef) -> object:
    """intercept + sum(coef_i * f_i) as one expression tree, summed pairwise: a chain of a library's hundreds
    of terms would nest deeper than the file format's parser accepts (expression.MAX_NESTING)."""
    terms = [Const(float(intercept))] + [Call("*", (Const(float(c)), f)) for c, f in zip(coef, features)]
    while len(terms) > 1:
        pairs = [Call("+", (a, b)) for a, b in zip(terms[0::2], terms[1::2])]
        terms = pairs + ([terms[-1]] if len(terms) % 2 else [])
    return terms[0]


def _hinge(a, b):
    """max0(a - b) as a tree."""
    return fold_constants(Call("max0", (Call("-", (a, b)),)))


def expression(features, intercept: float, coef, lo: float | None, hi: float | None, variables) -> SymbolicExpression:
    """clip(intercept + coef . features, lo, hi) as a SymbolicExpression (see the module's docstring)."""
    g = _linear(features, intercept, coef)
    if lo is None:  # a ceiling only
        return SymbolicExpression((_hinge(Const(hi), g),), (-1.0,), float(hi), variables)
    terms = [(_hinge(g, Const(lo)), 1.0)] + ([(_hinge(g, Const(hi)), -1.0)] if hi is not None else [])
    return SymbolicExpression(tuple(t for t, _ in terms), tuple(c for _, c in terms), float(lo), variables)


def refit(expr: SymbolicExpression, X, y, bounds: tuple, w=None) -> SymbolicExpression:
    """The features of a learner's expression, their coefficients refitted inside ``bounds`` = (lo, hi)."""
    lo, hi = bounds
    if not expr.features:
        value = float(clip(expr.intercept, lo, hi))
        return SymbolicExpression((), (), value, expr.variables)
    B = basis_matrix(expr.features, np.asarray(X, dtype=float))
    intercept, coef = fit_coefficients(B, np.asarray(y, dtype=float), lo, hi, w)
    return expression(expr.features, intercept, coef, lo, hi, expr.variables)
