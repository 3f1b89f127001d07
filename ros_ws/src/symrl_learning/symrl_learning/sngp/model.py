"""A fitted SNGP model as data: bias + sum of coefficient * feature expression.

This is what a fit extracts from the population and what serialization
stores. Prediction evaluates these expressions with program.py (bit for bit
expression.py's result, faster), so a model predicts the same before and after a JSON round trip
(floats are written with repr, which round-trips exactly).

Dictionary form (``to_dict``; the per-output entry of ``symrl.model/1``)::

    {"expression": "<intercept> + <c0> * <f0> + ...",   # informative, checked on load
     "features":   ["x0", "sin(x0)", "sign((x0 - x1))", ...],
     "coef":       [c0, c1, ...],
     "intercept":  b,
     "complexity": <sum of the feature trees' node counts>,
     "variables":  ["alpha[k]", "alpha[k-1]", "u[k-1]", "u[k]"]}  # name of x0, x1, ...

Variables appear in expression text as x0..x{n-1} (column i of the model
input); ``variables`` maps them to readable names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from symrl_common.numbers import is_finite_number

from . import kernels
from .expression import ExpressionError, Node, evaluate, parse, size, to_sympy, to_text
from .features import normalized_weights
from .program import Program


class ModelDictError(ValueError):
    """A model dictionary is malformed; ``field`` names the offending entry."""

    def __init__(self, field: str, problem: str):
        super().__init__(f"{field}: {problem}")
        self.field = field
        self.problem = problem


def _finite_float(value, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelDictError(field, f"must be a number, got {type(value).__name__}")
    if not is_finite_number(value):
        raise ModelDictError(field, f"must be finite, got {value!r:.40}")
    return float(value)


@dataclass(frozen=True)
class SymbolicExpression:
    """intercept + sum(coef[i] * features[i]) over inputs x0..x{n_vars-1}."""

    features: tuple[Node, ...]
    coef: tuple[float, ...]
    intercept: float
    variables: tuple[str, ...]

    @property
    def n_vars(self) -> int:
        return len(self.variables)

    @property
    def feature_texts(self) -> list[str]:
        return [to_text(f) for f in self.features]

    @property
    def complexity(self) -> int:
        return sum(size(f) for f in self.features)

    def text(self) -> str:
        parts = [repr(float(self.intercept))]
        parts += [f"{float(c)!r} * {t}" for c, t in zip(self.coef, self.feature_texts)]
        return " + ".join(parts)

    def feature_matrix(self, X: np.ndarray) -> list[np.ndarray]:
        memo: dict = {}
        return [evaluate(f, X, memo) for f in self.features]

    def condition(self, X: np.ndarray, sample_weight=None) -> float | None:
        """Condition number of the model's regressors on the rows of X, each centred and scaled to unit
        spread; None when they are linearly dependent there.

        Centred, because an offset that the intercept absorbs cancels exactly everywhere. It bounds how
        far coefficients can cancel: a model can amplify an error in one regressor (the closed loop leaving
        the data) up to about this much. It does not prove cancellation: the lags of a fast-sampled output
        are nearly collinear by nature (the arm's demo model has 2828 with coefficients 1.88 and -0.88).
        """
        w = normalized_weights(np.asarray(X).shape[0], sample_weight)
        cols = []
        for c in self.feature_matrix(np.asarray(X, dtype=float)):
            c = np.sqrt(w) * (c - kernels.dot(w, c))
            norm = math.sqrt(kernels.dot(c, c))
            if norm > 0:  # a column constant on the data is the intercept's: no cancellation to measure
                cols.append(c / norm)
        if len(cols) < 2:
            return 1.0
        s = kernels.svd(np.column_stack(cols))[1]
        return float(s[0] / s[-1]) if s[-1] > s[0] * np.finfo(float).eps else None

    def __getstate__(self):
        # The compiled program (and its work arrays) is rebuilt on first use, not pickled.
        return {k: v for k, v in self.__dict__.items() if k not in ("program", "_coef_array")}

    @cached_property
    def program(self) -> Program:
        """The features as one straight-line program (program.py), built on first use."""
        return Program(self.features)

    @cached_property
    def _coef_array(self) -> np.ndarray:
        """The coefficients as the float array Program.linear takes, made once (not per step)."""
        return np.array(self.coef, dtype=float)

    def predict(self, X) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.n_vars:
            raise ValueError(f"X must have shape (n, {self.n_vars}), got {X.shape}")
        # Elementwise sums in a fixed order, not BLAS: same bits on any machine and layout.
        return self.program.linear(X, float(self.intercept), self._coef_array)

    def to_sympy(self, symbols=None):
        import sympy

        if symbols is None:
            symbols = [sympy.Symbol(_symbol_name(n, i)) for i, n in enumerate(self.variables)]
        expr = sympy.Float(float(self.intercept))
        for c, f in zip(self.coef, self.features):
            expr = expr + sympy.Float(float(c)) * to_sympy(f, symbols)
        return expr

    def to_dict(self) -> dict:
        return {
            "expression": self.text(),
            "features": self.feature_texts,
            "coef": [float(c) for c in self.coef],
            "intercept": float(self.intercept),
            "complexity": self.complexity,
            "variables": list(self.variables),
        }

    @classmethod
    def from_dict(cls, d) -> "SymbolicExpression":
        """Parse and check a dictionary of ``to_dict`` form; ModelDictError names the bad field."""
        if not isinstance(d, dict):
            raise ModelDictError("<model>", f"must be an object, got {type(d).__name__}")
        for key in ("features", "coef", "intercept", "variables", "expression", "complexity"):
            if key not in d:
                raise ModelDictError(key, "missing")
        variables = d["variables"]
        if not isinstance(variables, list) or not variables or not all(isinstance(v, str) for v in variables):
            raise ModelDictError("variables", "must be a non-empty list of strings")
        if len(set(variables)) != len(variables):
            raise ModelDictError("variables", "names must be unique")
        feats, coef = d["features"], d["coef"]
        if not isinstance(feats, list):
            raise ModelDictError("features", "must be a list of expression strings")
        if not isinstance(coef, list) or len(coef) != len(feats):
            raise ModelDictError("coef", f"must be a list of {len(feats)} numbers (one per feature)")
        nodes = []
        for i, text in enumerate(feats):
            try:
                nodes.append(parse(text, n_vars=len(variables)))
            except ExpressionError as exc:
                raise ModelDictError(f"features[{i}]", str(exc)) from None
        coefs = tuple(_finite_float(c, f"coef[{i}]") for i, c in enumerate(coef))
        intercept = _finite_float(d["intercept"], "intercept")
        model = cls(tuple(nodes), coefs, intercept, tuple(variables))
        if not isinstance(d["expression"], str) or d["expression"] != model.text():
            raise ModelDictError("expression", "does not match features, coef and intercept")
        if isinstance(d["complexity"], bool) or d["complexity"] != model.complexity:
            raise ModelDictError("complexity", f"must be {model.complexity} for these features")
        return model


def _symbol_name(name: str, i: int) -> str:
    """A readable sympy symbol name: alpha[k-1] -> alpha_{k-1}; fallback x<i>."""
    import re

    m = re.fullmatch(r"([A-Za-z][A-Za-z0-9_]*)\[(k(?:[-+]\d+)?)\]", name)
    if m:
        return f"{m.group(1)}_{{{m.group(2)}}}"
    if re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
        return name
    return f"x{i}"
