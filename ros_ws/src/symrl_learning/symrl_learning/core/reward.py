"""Reward specifications: data, not code (eq. 3 of the paper). No ROS.

A spec is a mapping, e.g. the paper's arm reward (eq. 15):

    {type: quadratic_tracking, output: alpha, reference: 0.7853981633974483}

  rho(xi_k, u_k, y_{k+1}) = -(weight * (reference - y)^2 + input_weight * u_k^2)

with y the output's current sample y_k (``on: current``, as in eqs. 12 and 15)
or its next one y_{k+1} (``on: next``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from symrl_learning.core.narx import NarxLayout

KNOWN_TYPES = ("quadratic_tracking",)


class RewardError(ValueError):
    pass


@dataclass(frozen=True)
class QuadraticTracking:
    output: str
    reference: float
    weight: float = 1.0
    input_weight: float = 0.0
    on: str = "current"

    def to_dict(self) -> dict:
        return {
            "type": "quadratic_tracking",
            "output": self.output,
            "reference": self.reference,
            "weight": self.weight,
            "input_weight": self.input_weight,
            "on": self.on,
        }

    def bind(self, layout: NarxLayout) -> "BoundReward":
        if self.output not in layout.outputs:
            raise RewardError(f"reward.output: {self.output!r} is not an output of the model {list(layout.outputs)}")
        i = layout.outputs.index(self.output)
        return BoundReward(self, layout.output_columns()[i], i)


@dataclass(frozen=True)
class BoundReward:
    """A reward tied to a layout's columns; evaluates vectorised."""

    spec: QuadraticTracking
    xi_column: int
    output_index: int

    def __call__(self, xi: np.ndarray, u: np.ndarray, y_next: np.ndarray) -> np.ndarray:
        s = self.spec
        y = xi[..., self.xi_column] if s.on == "current" else y_next[..., self.output_index]
        r = -s.weight * (s.reference - y) ** 2
        if s.input_weight:
            r = r - s.input_weight * np.asarray(u, dtype=float) ** 2
        return r


def parse_reward(doc, source: str = "reward") -> QuadraticTracking:
    if not isinstance(doc, dict):
        raise RewardError(f"{source}: must be a mapping, got {doc!r}")
    kind = doc.get("type")
    if kind not in KNOWN_TYPES:
        raise RewardError(f"{source}.type: {kind!r} is not one of {KNOWN_TYPES}")
    unknown = sorted(set(doc) - {"type", "output", "reference", "weight", "input_weight", "on"})
    if unknown:
        raise RewardError(f"{source}: unknown field(s) {unknown}")
    try:
        spec = QuadraticTracking(
            output=str(doc["output"]),
            reference=float(doc["reference"]),
            weight=float(doc.get("weight", 1.0)),
            input_weight=float(doc.get("input_weight", 0.0)),
            on=str(doc.get("on", "current")),
        )
    except KeyError as err:
        raise RewardError(f"{source}: missing field {err.args[0]!r}") from None
    except (TypeError, ValueError) as err:
        raise RewardError(f"{source}: {err}") from None
    for name in ("reference", "weight", "input_weight"):
        if not math.isfinite(getattr(spec, name)):
            raise RewardError(f"{source}.{name}: must be finite, got {getattr(spec, name)}")
    if spec.on not in ("current", "next"):
        raise RewardError(f"{source}.on: must be 'current' or 'next', got {spec.on!r}")
    return spec
