"""The fixed library of the least-squares and SINDy learners, as expression trees. No ROS.

Features are built as text and parsed with sngp.expression's parser, so they
are the very nodes a model file holds and they evaluate with the same
(clipped) semantics as SNGP's features.
"""

from __future__ import annotations

from itertools import combinations_with_replacement

import numpy as np

from symrl_learning.sngp.expression import evaluate, parse, parse_named
from symrl_learning.sngp.functions import resolve_function_set

# Unary functions that the monomials already hold (square(x) = x * x); not added twice.
_POLYNOMIAL = {"square", "cube"}


def library(n_vars: int, degree: int, functions=()) -> list:
    """Monomials of x0..x{n_vars-1} of degree 1..degree, then f(x_i) for each unary f of ``functions``."""
    if degree < 1:
        raise ValueError(f"model.degree must be >= 1, got {degree}")
    texts = []
    for d in range(1, degree + 1):
        texts += [" * ".join(f"x{i}" for i in combo) for combo in combinations_with_replacement(range(n_vars), d)]
    unary = [f.name for f in resolve_function_set(functions) if f.arity == 1 and f.name not in _POLYNOMIAL] \
        if functions else []
    texts += [f"{name}(x{i})" for name in unary for i in range(n_vars)]
    return [parse(t, n_vars=n_vars) for t in texts]


def named_features(texts, variables) -> list:
    """Extra library terms written in the model's column names (``sign(alpha[k] - alpha[k-1])``), parsed by
    the expression grammar, so a model file that holds them loads without executing code.

    ValueError naming the entry: a name that is not a column, or a text outside the grammar."""
    return [parse_named(text, variables) for text in texts]


def basis_matrix(features, X: np.ndarray) -> np.ndarray:
    """(n, len(features)): each feature evaluated on the rows of X."""
    memo: dict = {}
    return np.column_stack([evaluate(f, X, memo) for f in features])
