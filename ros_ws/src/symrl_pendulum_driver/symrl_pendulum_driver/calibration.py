"""Encoder counts to the paper's angle: alpha = 0 hanging down, pi pointing up."""

from __future__ import annotations

import math
from dataclasses import dataclass

WRAP_MODES = ("none", "zero_to_two_pi", "minus_pi_to_pi")


@dataclass(frozen=True)
class Calibration:
    counts_per_rev: int = 2000
    zero_offset: int = 0  # raw count with the link hanging down
    direction: int = 1  # +1 if counts grow with alpha (the paper's sense), else -1
    # "none" keeps the angle continuous, as the paper's data are (they are not
    # wrapped); a wrapped angle jumps by 2 pi, which a NARX regressor sees as a step.
    wrap: str = "none"

    def __post_init__(self):
        if self.counts_per_rev <= 0:
            raise ValueError(f"counts_per_rev must be positive, got {self.counts_per_rev}")
        if self.direction not in (1, -1):
            raise ValueError(f"direction must be +1 or -1, got {self.direction}")
        if self.wrap not in WRAP_MODES:
            raise ValueError(f"wrap must be one of {WRAP_MODES}, got {self.wrap!r}")

    @property
    def resolution(self) -> float:
        """One count in rad."""
        return 2.0 * math.pi / self.counts_per_rev

    def alpha(self, count: int) -> float:
        a = self.direction * (count - self.zero_offset) * self.resolution
        if self.wrap == "zero_to_two_pi":
            a = a % (2.0 * math.pi)
        elif self.wrap == "minus_pi_to_pi":
            a = (a + math.pi) % (2.0 * math.pi) - math.pi
        return a
