"""The regressor window a controller keeps from measurements. No ROS.

Shared by the policy node and every closed loop of the stack (rollout.py), so
all of them act on exactly the same regressors. It holds the last samples of
one unbroken stretch (consecutive steps since a reset); a reset (step 0), a
gap or a repeated step starts it afresh, and it is full once it has
max(ny, nu) consecutive samples, the same rows the NARX data set starts from.

With an actuation delay of d samples it also keeps the controller's last d
decisions (``sent``): the inputs already on their way to the plant, which the
policy predicts through. They count only within the stretch, so the window is
full once d decisions (the safe inputs of the warm-up) have been sent in it.

A window serves ``batch`` plants stepped together (a closed loop run from many
starts at once); the policy node uses one. ``at_rest`` fills it as if each
plant had been at rest at its first sample under u = 0 (what selection on the
symbolic model assumes of its starts). With ``start_at_rest`` a reset does the same: a stretch that
begins at step 0 starts full, as if the plant had rested at that first sample under u = 0,
so the controller decides from the first sample on, as selection assumed (for plants whose resets
leave them at rest, as every evaluation start is; a gap or a free run still fills the window).
"""

from __future__ import annotations

import numpy as np

from symrl_learning.core.narx import NarxLayout


class RegressorWindow:
    def __init__(self, layout: NarxLayout, input_delay: int = 0, batch: int = 1, start_at_rest: bool = False):
        self.layout = layout
        self.input_delay = int(input_delay)
        self.start_at_rest = bool(start_at_rest)
        self.batch = int(batch)
        self.need = max(layout.ny, layout.nu)
        n_out = len(layout.outputs)
        # history[:, i] = [y (n_out), u_applied] of the i-th newest-but-(need-1-i) sample
        self.history = np.zeros((self.batch, self.need, n_out + 1))
        self.pending = np.zeros((self.batch, self.input_delay))
        self.count = 0  # samples of the current stretch held (at most need)
        self.n_pending = 0
        self.last_step: int | None = None
        self.breaks = 0  # resets and gaps seen
        # Where each entry of xi_k sits in history (newest sample last): y lags per output, then u lags.
        # u_applied of sample k is u_{k-1}.
        last = self.need - 1
        rows = [last - j for i in range(n_out) for j in range(layout.ny)] + [last - j for j in range(layout.nu - 1)]
        cols = [i for i in range(n_out) for _ in range(layout.ny)] + [n_out] * (layout.nu - 1)
        self._rows, self._cols = np.array(rows, dtype=np.intp), np.array(cols, dtype=np.intp)

    @staticmethod
    def warmup(layout: NarxLayout, input_delay: int = 0, start_at_rest: bool = False) -> int:
        """Samples after a reset for which a controller on this window sends its safe input."""
        return 0 if start_at_rest else layout.first_row + int(input_delay)

    @classmethod
    def for_policy(cls, policy, batch: int = 1, start_at_rest: bool = False) -> "RegressorWindow":
        """The window a GreedyPolicy acts on: its layout and its input delay."""
        return cls(policy.layout, policy.input_delay, batch, start_at_rest)

    def clear(self) -> None:
        self.count = 0
        self.n_pending = 0
        self.last_step = None

    def at_rest(self, y0) -> None:
        """Full, as after max(ny, nu) samples at rest at y0 (batch, n_out) under u = 0, nothing on the way."""
        y0 = np.asarray(y0, dtype=float).reshape(self.batch, -1)
        self.history[:, :, :-1] = y0[:, None, :]
        self.history[:, :, -1] = 0.0
        self.pending[:] = 0.0
        self.count, self.n_pending = self.need, self.input_delay
        self.last_step = -1  # the next sample, step 0, continues the stretch

    def push(self, step: int, y, u_applied) -> bool:
        """Add sample ``step`` (y: (batch, n_out), u_applied: (batch,)); True when it started a new stretch."""
        fresh = self.last_step is None or step != self.last_step + 1
        if fresh:
            if self.last_step is not None:
                self.breaks += 1
            self.count = 0
            self.n_pending = 0
            if self.start_at_rest and step == 0:  # a reset: at rest at this sample (the class's docstring)
                self.at_rest(y)
        h = self.history
        h[:, :-1] = h[:, 1:].copy()
        h[:, -1, :-1] = np.asarray(y, dtype=float).reshape(self.batch, -1)
        h[:, -1, -1] = u_applied
        self.count = min(self.count + 1, self.need)
        self.last_step = int(step)
        return fresh

    def sent(self, u) -> None:
        """The controller sent u (batch,) for the newest samples (kept only with an input delay)."""
        if self.input_delay:
            self.pending[:, :-1] = self.pending[:, 1:].copy()
            self.pending[:, -1] = u
            self.n_pending = min(self.n_pending + 1, self.input_delay)

    @property
    def full(self) -> bool:
        return self.count == self.need and self.n_pending == self.input_delay

    def pending_inputs(self) -> np.ndarray:
        """u_k .. u_{k+d-1} (batch, d): the decisions sent and not yet applied, oldest first."""
        return self.pending.copy()

    def regressor(self) -> np.ndarray:
        """xi_k (batch, d_xi) of the newest samples; only valid when the samples are there."""
        if self.count != self.need:
            raise ValueError(f"window has {self.count} of {self.need} samples")
        return self.history[:, self._rows, self._cols]
