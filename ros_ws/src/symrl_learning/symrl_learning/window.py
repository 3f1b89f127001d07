"""The regressor window a controller keeps from measurements. No ROS.

Shared by the policy node and the pure closed-loop engine, so both act on
exactly the same regressors. It holds the last samples of one unbroken stretch
(consecutive steps since a reset); a reset (step 0), a gap or a repeated step
starts it afresh, and it is full once it has max(ny, nu) consecutive samples,
the same rows the NARX data set starts from.

With an actuation delay of d samples it also keeps the controller's last d
decisions (``sent``): the inputs already on their way to the plant, which the
policy predicts through. They count only within the stretch, so the window is
full once d decisions (the safe inputs of the warm-up) have been sent in it.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from symrl_learning.narx import NarxLayout


class RegressorWindow:
    def __init__(self, layout: NarxLayout, input_delay: int = 0):
        self.layout = layout
        self.input_delay = int(input_delay)
        self.need = max(layout.ny, layout.nu)
        self.y: deque = deque(maxlen=self.need)
        self.u_applied: deque = deque(maxlen=self.need)
        self.pending: deque = deque(maxlen=self.input_delay)
        self.last_step: int | None = None
        self.breaks = 0  # resets and gaps seen

    @classmethod
    def for_policy(cls, policy) -> "RegressorWindow":
        """The window a GreedyPolicy acts on: its layout and its input delay."""
        return cls(policy.layout, policy.input_delay)

    def clear(self) -> None:
        self.y.clear()
        self.u_applied.clear()
        self.pending.clear()
        self.last_step = None

    def push(self, step: int, y, u_applied: float) -> bool:
        """Add sample ``step``; returns True when it started a new stretch."""
        fresh = self.last_step is None or step != self.last_step + 1
        if fresh:
            if self.last_step is not None:
                self.breaks += 1
            self.y.clear()
            self.u_applied.clear()
            self.pending.clear()
        self.y.append(np.asarray(y, dtype=float))
        self.u_applied.append(float(u_applied))
        self.last_step = int(step)
        return fresh

    def sent(self, u: float) -> None:
        """The controller sent u for the newest sample (kept only with an input delay)."""
        self.pending.append(float(u))

    @property
    def full(self) -> bool:
        return len(self.y) == self.need and len(self.pending) == self.input_delay

    def pending_inputs(self) -> np.ndarray:
        """u_k .. u_{k+d-1}: the decisions sent and not yet applied, oldest first."""
        return np.array(self.pending, dtype=float)

    def regressor(self) -> np.ndarray:
        """xi_k of the newest sample; only valid when full."""
        if len(self.y) != self.need:
            raise ValueError(f"window has {len(self.y)} of {self.need} samples")
        lay = self.layout
        ys = list(self.y)[::-1]  # newest first: y_k, y_{k-1}, ...
        us = list(self.u_applied)[::-1]  # u_applied of sample k is u_{k-1}
        lags_y = [ys[j][i] for i in range(len(lay.outputs)) for j in range(lay.ny)]
        return np.array(lags_y + us[: lay.nu - 1], dtype=float)
