"""Numbers as files and messages give them (JSON and YAML alike): the one finite-number check. No ROS.

JSON and YAML integers have no size limit and Python reads them exactly, but a
double holds at most about 1.8e308: ``float(10**400)`` raises OverflowError,
which no field check expects. The readers therefore give an integer no double
holds as +-inf, as Python already reads the float 1e400, and every field that
wants a number refuses it as not finite, naming the field.
"""

from __future__ import annotations

import math


def int_or_inf(value: int) -> int | float:
    """``value``, or +-inf where no double holds it."""
    try:
        float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf
    return value


def is_finite_number(value) -> bool:
    """A number (not a bool) that a double holds and that is finite."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an int too large for a double (a dictionary built in code, not read)
        return False
