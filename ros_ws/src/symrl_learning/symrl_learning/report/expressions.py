"""Expressions people can read: the regressors' own names, simplified, with the digits that matter. No ROS.

The files keep every coefficient at full precision (that is what loads);
what people read — logs, summaries, the ``readable`` field of model.json — is
this form: each constant rounded to the fewest significant digits that keep
the validation RMSE within 1 % of the full-precision one (measured, not
assumed), then, for expressions of at most MAX_EXPAND_OPS operations, expanded
by sympy so that like terms merge, in names such as
``alpha[k]`` and ``u[k-1]``.
"""

from __future__ import annotations

import numpy as np

from symrl_learning.sngp.expression import Call, Const, Var
from symrl_learning.sngp.model import SymbolicExpression

SLACK = 0.01  # rounding may cost at most this fraction of the validation RMSE
# Expanding products of sums grows exponentially with their nesting: a hopper model of cubes of sums
# held learn for minutes. Larger expressions are written rounded and named, not expanded.
MAX_EXPAND_OPS = 120


def _round(value: float, digits: int) -> float:
    return float(f"{value:.{digits}g}")


def _round_node(node, digits: int):
    if isinstance(node, Const):
        return Const(_round(node.value, digits))
    if isinstance(node, Var):
        return node
    return Call(node.name, tuple(_round_node(a, digits) for a in node.args))


def rounded(expr: SymbolicExpression, digits: int) -> SymbolicExpression:
    """The expression with every constant and coefficient rounded to ``digits`` significant digits."""
    return SymbolicExpression(tuple(_round_node(f, digits) for f in expr.features),
                              tuple(_round(c, digits) for c in expr.coef), _round(expr.intercept, digits),
                              expr.variables)


def digits_that_matter(expr: SymbolicExpression, X, y) -> int:
    """The fewest significant digits (2..17) whose rounding keeps the RMSE on (X, y) within SLACK."""
    from symrl_learning.sngp.runs import rmse

    full = rmse(expr.predict(X), y)
    for digits in range(2, 17):
        if rmse(rounded(expr, digits).predict(X), y) <= full * (1 + SLACK) + 1e-300:
            return digits
    return 17


def readable(expr: SymbolicExpression, X_val, y_val) -> str:
    """The expression in its variables' names, rounded (digits_that_matter on the validation rows), expanded."""
    import sympy

    digits = digits_that_matter(expr, np.asarray(X_val, float), np.asarray(y_val, float))
    symbols = [sympy.Symbol(name) for name in expr.variables]
    plain = rounded(expr, digits).to_sympy(symbols)
    if sympy.count_ops(plain) > MAX_EXPAND_OPS:
        return sympy.sstr(plain, full_prec=False)
    expanded = sympy.expand(plain)
    best = min((plain, expanded), key=lambda e: len(sympy.sstr(e, full_prec=False)))
    return sympy.sstr(best, full_prec=False)
