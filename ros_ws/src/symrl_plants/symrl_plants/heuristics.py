"""Feedback heuristics on measured outputs, by name: the one registry excitation protocols (``type:
heuristic``), a plant spec's ``baseline`` and evaluation read."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


def hopper_heuristic(y1_k, y1_km1, high: float = 200.0):
    """Eq. (13): stiffen while the body rises, soften while it falls (elementwise)."""
    return high * np.sign(np.subtract(y1_k, y1_km1))


@dataclass(frozen=True)
class Heuristic:
    """u_k = rule(y_k, y_{k-1}) of one output (elementwise); before the second sample y_{k-1} = y_k."""

    output: str
    rule: Callable

    def __call__(self, y_k, y_km1):
        return self.rule(y_k, y_km1)


HEURISTICS: dict[str, Heuristic] = {
    "hopper_eq13": Heuristic("y1", hopper_heuristic),
}
