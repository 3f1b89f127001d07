"""Feedback heuristics on measured outputs, usable by excitation and tests."""

from __future__ import annotations


def hopper_heuristic(y1_k: float, y1_km1: float, high: float = 200.0) -> float:
    """Eq. (13): stiffen while the body rises, soften while it falls."""
    d = y1_k - y1_km1
    if d < 0.0:
        return -high
    if d > 0.0:
        return high
    return 0.0
