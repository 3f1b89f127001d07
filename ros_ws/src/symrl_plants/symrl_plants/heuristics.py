"""Feedback heuristics on measured outputs, usable by excitation, evaluation and tests."""

from __future__ import annotations

import numpy as np


def hopper_heuristic(y1_k, y1_km1, high: float = 200.0):
    """Eq. (13): stiffen while the body rises, soften while it falls (elementwise)."""
    return high * np.sign(np.subtract(y1_k, y1_km1))
