"""How a closed loop is run and judged from a start: one record wherever a policy is judged. No ROS.

The learn config's ``physical_check`` section gives it (io/learn_config.py); ``evaluate`` builds one from
its flags. ``judge`` (pipeline/evaluation.py) reads the tolerance and the reach time; the rollouts read the
duration, the actuation delay and whether the controller's window starts full.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class Criterion:
    duration_s: float = 5.0  # each run's length
    tolerance: float = 0.1  # a start counts when the output stays this close to the reference ...
    reach_within_s: float = 5.0  # ... from this time on to the end of the run
    # The controller decides from each start's first sample, as if the plant had rested there (the policy
    # node's ``start_at_rest``); otherwise it sends the safe input while its window fills.
    start_at_rest: bool = False
    input_delay: int = 0  # samples from a decision to its application on the plant
    # Outputs every sample of the run must keep strictly inside, (name, low, high): a cart on its track. A
    # plant's spec adds its own (``output_limits``, the cart-pole's end stops) wherever it is judged.
    keep_within: tuple[tuple[str, float, float], ...] = ()

    def steps(self, ts: float) -> int:
        """The run's length in samples of period ``ts``."""
        return int(round(self.duration_s / ts))

    def reached(self, settle_time: float | None) -> bool:
        """Whether a run that stays within the tolerance from ``settle_time`` on (None: never) counts."""
        return settle_time is not None and settle_time <= self.reach_within_s

    def with_limits(self, limits) -> "Criterion":
        """This criterion with more outputs to keep inside (a plant spec's ``output_limits``), each once."""
        extra = tuple(tuple(lim) for lim in limits if tuple(lim) not in self.keep_within)
        return replace(self, keep_within=self.keep_within + extra) if extra else self

    def inside(self, outputs, y) -> np.ndarray:
        """Per run, whether every sample of y (runs, samples, outputs in ``outputs`` order) keeps inside."""
        y = np.asarray(y, dtype=float)
        ok = np.ones(y.shape[0], dtype=bool)
        for name, lo, hi in self.keep_within:
            v = y[:, :, list(outputs).index(name)]
            ok &= np.all((v > lo) & (v < hi), axis=1)
        return ok

    def describe(self) -> str:
        inside = "".join(f", {name} inside ({lo:g}, {hi:g})" for name, lo, hi in self.keep_within)
        return (f"within {self.reach_within_s:g} s, then within {self.tolerance:g} of the reference "
                f"to {self.duration_s:g} s{inside}")
