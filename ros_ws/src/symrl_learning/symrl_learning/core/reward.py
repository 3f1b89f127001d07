"""Reward specifications: data, not code (eq. 3 of the paper). No ROS.

A reward is a sum of weighted quadratic terms, negated:

    rho(xi_k, u_k, y_{k+1}) = -( sum_i w_i e_i^2 + sum_j w_j d_j^2 + w_u u_k^2 )

with e_i = y - reference (an output's error), d_j = y - y_prev (an output's
difference over one Ts, a velocity proxy) and u_k the input. ``on`` says which
sample the output terms look at: the current one, y = y_k and y_prev = y_{k-1}
(as in eqs. 12 and 15; a difference term then needs ny >= 2), or the next,
y = y_{k+1} and y_prev = y_k. An output listed in ``angles`` is periodic: its
error and difference are wrapped to (-pi, pi], so pi and 3 pi are the same
upright.

In a file (learn config, policy.json) the general form is

    {type: quadratic, on: current, angles: [alpha],
     terms: [{output: alpha, reference: 3.14159, weight: 1.0},
             {output: alpha, difference: true, weight: 0.01},
             {input: true, weight: 0.001}]}

and the paper's eq. (15) is the short form, the default of the configs:

    {type: quadratic_tracking, output: alpha, reference: 0.7853981633974483}

(``weight`` and ``input_weight`` optional), read into the same reward.

Any other reward is an expression in the names of the regressor's columns, the input ``u[k]`` and
the next outputs (``theta[k+1]``), in the grammar of model files (sngp/expression.py: + - *, numbers,
and the function set's sin, cos, exp, square, ...; parsed, never evaluated as code), with the target
that a closed loop is judged by:

    {type: expression, target: {output: theta, reference: 3.14159},
     expression: "exp(-8.0 * (square(x[k] + 0.6 * sin(theta[k])) + square(0.6 + 0.6 * cos(theta[k])))) - 1"}

(PILCO's saturating reward on the cart-pole's pole tip: its distance d from the upright tip, exp(-d^2 /
(2 * 0.25^2)) - 1). Only a target output in ``angles`` has its error wrapped; in the expression the angle
is what it is, so write it through sin and cos.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from symrl_learning.core.narx import NarxLayout
from symrl_learning.sngp.expression import ExpressionError, evaluate, parse_named

KNOWN_TYPES = ("quadratic_tracking", "quadratic", "expression")


class RewardError(ValueError):
    pass


@dataclass(frozen=True)
class Term:
    """One quadratic term: an output's error to a reference, an output's difference, or the input."""

    kind: str  # "error" | "difference" | "input"
    weight: float = 1.0
    output: str | None = None
    reference: float = 0.0

    def to_dict(self) -> dict:
        if self.kind == "input":
            return {"input": True, "weight": self.weight}
        if self.kind == "difference":
            return {"output": self.output, "difference": True, "weight": self.weight}
        return {"output": self.output, "reference": self.reference, "weight": self.weight}


def wrap(angle):
    """An angle (difference) in (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2 * np.pi)


class _Judged:
    """What closed loops are judged and plotted by: the tracked error term (``tracked``) of a reward."""

    @property
    def output(self) -> str:
        return self.tracked.output

    @property
    def reference(self) -> float:
        return self.tracked.reference

    def error(self, y, output: str | None = None):
        """y minus the tracked reference, wrapped where the output is an angle."""
        e = np.asarray(y, dtype=float) - self.reference
        return wrap(e) if (output or self.output) in self.angles else e


@dataclass(frozen=True)
class QuadraticReward(_Judged):
    terms: tuple[Term, ...]
    on: str = "current"
    angles: tuple[str, ...] = ()
    short_form: bool = False  # written back as quadratic_tracking (the paper's form it was read from)

    @property
    def tracked(self) -> Term:
        """The first error term: the output and reference a closed loop is judged by."""
        return next(t for t in self.terms if t.kind == "error")

    def with_angles(self, angles) -> "QuadraticReward":
        """The reward with these periodic outputs; written back in the general form (the short one has no
        angles)."""
        return replace(self, angles=tuple(angles), short_form=False)

    def to_dict(self) -> dict:
        if self.short_form:
            err = self.tracked
            inputs = [t for t in self.terms if t.kind == "input"]
            return {"type": "quadratic_tracking", "output": err.output, "reference": err.reference,
                    "weight": err.weight, "input_weight": inputs[0].weight if inputs else 0.0, "on": self.on}
        return {"type": "quadratic", "on": self.on, "angles": list(self.angles),
                "terms": [t.to_dict() for t in self.terms]}

    def bind(self, layout: NarxLayout, where: str = "reward") -> "BoundReward":
        """The reward on ``layout``'s columns; ``where`` (a file's field) starts a refusal's message."""
        for t in self.terms:
            if t.output is not None and t.output not in layout.outputs:
                raise RewardError(f"{where}: {t.output!r} is not an output of the model {list(layout.outputs)}")
            if t.kind == "difference" and self.on == "current" and layout.ny < 2:
                raise RewardError(f"{where}: a difference of {t.output!r} on the current sample needs y[k-1] "
                                  f"in the regressor (ny >= 2); the layout has ny = {layout.ny}")
        for a in self.angles:
            if a not in layout.outputs:
                raise RewardError(f"{where}.angles: {a!r} is not an output of the model {list(layout.outputs)}")
        return BoundReward(self, layout)


def expression_variables(layout: NarxLayout) -> tuple[str, ...]:
    """The names an expression reward may use: the regressor's columns, the input u[k], the next outputs."""
    return layout.columns + tuple(f"{y}[k+1]" for y in layout.outputs)


@dataclass(frozen=True)
class ExpressionReward(_Judged):
    """rho = an expression of the regressor, the input and the next outputs; judged by ``target``."""

    text: str
    tracked: Term  # the error term closed loops are judged and plotted by (its weight unused)
    angles: tuple[str, ...] = ()
    on: str = field(default="current", init=False)  # the target is judged on the current sample

    def with_angles(self, angles) -> "ExpressionReward":
        return ExpressionReward(self.text, self.tracked, tuple(angles))

    def to_dict(self) -> dict:
        return {"type": "expression", "expression": self.text, "angles": list(self.angles),
                "target": {"output": self.output, "reference": self.reference}}

    def bind(self, layout: NarxLayout, where: str = "reward") -> "BoundExpression":
        if self.output not in layout.outputs:
            raise RewardError(f"{where}.target.output: {self.output!r} is not an output of the model "
                              f"{list(layout.outputs)}")
        for a in self.angles:
            if a not in layout.outputs:
                raise RewardError(f"{where}.angles: {a!r} is not an output of the model {list(layout.outputs)}")
        try:
            node = parse_named(self.text, expression_variables(layout))
        except ExpressionError as err:
            raise RewardError(f"{where}.expression: {err}") from None
        return BoundExpression(self, layout, node)


def QuadraticTracking(output: str, reference: float, weight: float = 1.0, input_weight: float = 0.0,
                      on: str = "current") -> QuadraticReward:
    """The paper's reward (eqs. 12, 15): -(weight (y - reference)^2 + input_weight u^2)."""
    terms = (Term("error", float(weight), output, float(reference)),)
    if input_weight:
        terms += (Term("input", float(input_weight)),)
    return QuadraticReward(terms, on, (), short_form=True)


class BoundReward:
    """A reward tied to a layout's columns; evaluates vectorised over rows."""

    def __init__(self, spec: QuadraticReward, layout: NarxLayout):
        self.spec = spec
        self.layout = layout
        self.output_index = layout.outputs.index(spec.output)  # the tracked output
        cols = layout.output_columns()
        # (kind, weight, where y is, where y_prev is, reference, wrapped) per term
        self._terms = []
        for t in spec.terms:
            if t.kind == "input":
                self._terms.append((t, None, None))
                continue
            i = layout.outputs.index(t.output)
            self._terms.append((t, i, cols[i]))

    def __call__(self, xi: np.ndarray, u: np.ndarray, y_next: np.ndarray) -> np.ndarray:
        current = self.spec.on == "current"
        total = None
        for t, i, c in self._terms:
            if t.kind == "input":
                v = np.asarray(u, dtype=float)
            else:
                y = xi[..., c] if current else y_next[..., i]
                if t.kind == "error":
                    v = y - t.reference
                else:
                    v = y - (xi[..., c + 1] if current else xi[..., c])
                if t.output in self.spec.angles:
                    v = wrap(v)
            part = t.weight * v**2
            total = part if total is None else total + part
        return -total


class BoundExpression:
    """An expression reward tied to a layout's columns (``BoundReward``'s interface)."""

    def __init__(self, spec: ExpressionReward, layout: NarxLayout, node):
        self.spec, self.layout, self._node = spec, layout, node
        self.output_index = layout.outputs.index(spec.output)  # the target's output

    def __call__(self, xi: np.ndarray, u: np.ndarray, y_next: np.ndarray) -> np.ndarray:
        xi = np.atleast_2d(np.asarray(xi, dtype=float))
        X = np.column_stack([xi, np.asarray(u, dtype=float).reshape(len(xi)),
                             np.asarray(y_next, dtype=float).reshape(len(xi), -1)])
        return evaluate(self._node, X)


_TERM_FIELDS = {"output", "reference", "weight", "difference", "input"}


def _number(doc, key, where, default=None):
    value = doc.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise RewardError(f"{where}.{key}: must be a number, got {doc.get(key)!r}") from None
    try:
        value = float(value)
    except OverflowError:  # an int no double holds
        value = math.inf
    if not math.isfinite(value):
        raise RewardError(f"{where}.{key}: must be finite, got {doc.get(key, default)!r:.40}")
    return value


def _flag(doc, key, where) -> None:
    """A term's ``input``/``difference`` is a boolean when given. Configs are read with YAML 1.2's booleans
    (io/yamlfile.py), so YAML 1.1's yes/no/on/off arrive as words: refuse them here, naming the fix, rather
    than read ``input: yes`` as a term without an output."""
    if key in doc and not isinstance(doc[key], bool):
        raise RewardError(f"{where}.{key}: must be true or false, got {doc[key]!r}")


def _term(doc, where) -> Term:
    if not isinstance(doc, dict):
        raise RewardError(f"{where}: must be a mapping, got {doc!r}")
    unknown = sorted(set(doc) - _TERM_FIELDS)
    if unknown:
        raise RewardError(f"{where}: unknown field(s) {unknown}")
    for flag in ("input", "difference"):
        _flag(doc, flag, where)
    weight = _number(doc, "weight", where, 1.0)
    if weight < 0:
        raise RewardError(f"{where}.weight: must be >= 0 (the reward is minus the weighted sum), got {weight}")
    if doc.get("input") is True:
        if set(doc) - {"input", "weight"}:
            raise RewardError(f"{where}: an input term has only 'input: true' and 'weight'")
        return Term("input", weight)
    if not isinstance(doc.get("output"), str):
        raise RewardError(f"{where}: needs 'output' (a name), or 'input: true'")
    if doc.get("difference") is True:
        if "reference" in doc:
            raise RewardError(f"{where}: a difference term has no reference")
        return Term("difference", weight, doc["output"])
    if "difference" in doc:
        raise RewardError(f"{where}.difference: must be true (or left out), got {doc['difference']!r}")
    if "reference" not in doc:
        raise RewardError(f"{where}: an error term needs 'reference'")
    return Term("error", weight, doc["output"], _number(doc, "reference", where))


def _angles(doc, source: str) -> tuple[str, ...]:
    angles = doc.get("angles", [])
    if not isinstance(angles, list) or not all(isinstance(a, str) for a in angles):
        raise RewardError(f"{source}.angles: must be a list of output names, got {angles!r}")
    return tuple(angles)


def _expression_reward(doc, source: str) -> ExpressionReward:
    unknown = sorted(set(doc) - {"type", "expression", "target", "angles"})
    if unknown:
        raise RewardError(f"{source}: unknown field(s) {unknown} (an expression reward has expression, "
                          "target, angles)")
    text = doc.get("expression")
    if not isinstance(text, str) or not text.strip():
        raise RewardError(f"{source}.expression: must be a text in the outputs' names, got {text!r}")
    target = doc.get("target")
    if not isinstance(target, dict) or set(target) != {"output", "reference"} or \
            not isinstance(target.get("output"), str):
        raise RewardError(f"{source}.target: must be {{output: NAME, reference: NUMBER}} (what a closed loop "
                          f"is judged by), got {target!r}")
    term = Term("error", 1.0, target["output"], _number(target, "reference", f"{source}.target"))
    return ExpressionReward(text, term, _angles(doc, source))


def parse_reward(doc, source: str = "reward") -> QuadraticReward | ExpressionReward:
    if not isinstance(doc, dict):
        raise RewardError(f"{source}: must be a mapping, got {doc!r}")
    kind = doc.get("type")
    if kind not in KNOWN_TYPES:
        raise RewardError(f"{source}.type: {kind!r} is not one of {KNOWN_TYPES}")
    if kind == "expression":
        return _expression_reward(doc, source)
    on = doc.get("on", "current")
    if on not in ("current", "next"):
        raise RewardError(f"{source}.on: must be 'current' or 'next', got {on!r}")
    if kind == "quadratic_tracking":
        unknown = sorted(set(doc) - {"type", "output", "reference", "weight", "input_weight", "on"})
        if unknown:
            raise RewardError(f"{source}: unknown field(s) {unknown}")
        if "output" not in doc or "reference" not in doc:
            missing = "output" if "output" not in doc else "reference"
            raise RewardError(f"{source}: missing field {missing!r}")
        if not isinstance(doc["output"], str):
            raise RewardError(f"{source}.output: must be an output's name, got {doc['output']!r}")
        for key in ("weight", "input_weight"):
            if _number(doc, key, source, 1.0 if key == "weight" else 0.0) < 0:
                raise RewardError(f"{source}.{key}: must be >= 0")
        return QuadraticTracking(doc["output"], _number(doc, "reference", source),
                                 _number(doc, "weight", source, 1.0), _number(doc, "input_weight", source, 0.0), on)
    unknown = sorted(set(doc) - {"type", "on", "angles", "terms"})
    if unknown:
        raise RewardError(f"{source}: unknown field(s) {unknown}")
    terms = doc.get("terms")
    if not isinstance(terms, list) or not terms:
        raise RewardError(f"{source}.terms: must be a non-empty list of terms")
    parsed = tuple(_term(t, f"{source}.terms[{i}]") for i, t in enumerate(terms))
    if not any(t.kind == "error" for t in parsed):
        raise RewardError(f"{source}.terms: needs at least one error term (an output and its reference)")
    return QuadraticReward(parsed, on, _angles(doc, source))
