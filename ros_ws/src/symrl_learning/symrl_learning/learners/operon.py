"""Operon (pyoperon) as a model learner, where it is installed. No ROS.

Operon searches expression trees with its own engine (float32 coefficients,
tuned locally). Its best tree is read back through sngp.expression's
whitelisting parser (Operon prints it in the same infix grammar given our
variable names), split into its top-level additive terms, and those terms'
coefficients are refitted by least squares in float64 (learners/least_squares):
the same linear head SNGP puts on its features, so the result is an ordinary
SymbolicExpression. Settings as Operon's authors would choose them for errors
of 1e-3 and below (benchmarks/bench_sngp.py says why): epsilon 1e-12, the rmse
objective, ten local-search iterations.
"""

from __future__ import annotations

from symrl_learning.learners.basis import basis_matrix
from symrl_learning.learners.least_squares import solve
from symrl_learning.sngp.expression import Call, Const, parse
from symrl_learning.sngp.functions import resolve_function_set
from symrl_learning.sngp.model import SymbolicExpression

# Our function names -> Operon's symbols; the rest of a function set has no Operon counterpart.
SYMBOLS = {"+": "add", "-": "sub", "*": "mul", "sin": "sin", "cos": "cos", "square": "square", "abs": "abs"}


class LearnerUnavailable(RuntimeError):
    """A learner whose package is not installed here."""


def symbols_of(functions) -> str:
    names = [SYMBOLS[f.name] for f in resolve_function_set(functions) if f.name in SYMBOLS]
    return ",".join(names + ["constant", "variable"])


def terms(node) -> list:
    """The top-level additive terms of a tree (constants dropped: the intercept holds them)."""
    if isinstance(node, Call) and node.name in ("+", "-"):
        return terms(node.args[0]) + terms(node.args[1])
    return [] if isinstance(node, Const) else [node]


def fit(X_train, y_train, variables, functions, seconds: float, seed: int, w_train=None) -> SymbolicExpression:
    try:
        from pyoperon.sklearn import SymbolicRegressor
    except ImportError:
        raise LearnerUnavailable("model.method operon needs pyoperon: .venv/bin/pip install -r "
                                 "requirements-peers.txt") from None
    reg = SymbolicRegressor(allowed_symbols=symbols_of(functions), max_length=50, max_depth=7,
                            population_size=500, generations=10**9, max_evaluations=10**12,
                            max_time=max(1, int(seconds)), n_threads=1, random_state=seed,
                            optimizer_iterations=10, epsilon=1e-12, objectives=["rmse"])
    reg.fit(X_train, y_train)  # pyoperon's fit takes no row weights; the refit below does
    names = [f"x{i}" for i in range(len(variables))]
    tree = parse(reg.get_model_string(reg.model_, 17, names), n_vars=len(variables))
    features = list(dict.fromkeys(terms(tree)))  # distinct, in order
    if not features:  # a constant model
        features = [parse("x0", n_vars=len(variables))]
    intercept, coef = solve(basis_matrix(features, X_train), y_train, w_train)
    return SymbolicExpression(tuple(features), tuple(float(c) for c in coef), intercept, tuple(variables))
