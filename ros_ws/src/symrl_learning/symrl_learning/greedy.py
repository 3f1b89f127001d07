"""The greedy policy of a V-function on a NARX model (eq. 7 of the paper). No ROS.

    u_k = argmax_{u in U} [ rho(xi_k, u, f(xi_k, u)) + gamma V(xi'_{k+1}(u)) ]

with xi'_{k+1}(u) the regressor shifted by the model's prediction f(xi_k, u)
and u. On a plant with an actuation delay of d samples (a decision at k is
applied from k+d on), the rule is applied at xi_{k+d}, predicted by the model
under the d inputs already sent and not yet applied: with an exact model this
is the undelayed optimum, shifted by d. Everything is vectorised over U (and over many regressors at once, for
simulation). ``refine`` adds the optional continuous step: a bounded 1-D
golden-section search for u between the argmax's neighbouring actions, on the
same objective.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from symrl_learning.narx import NarxLayout
from symrl_learning.reward import BoundReward

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


@dataclass
class GreedyPolicy:
    layout: NarxLayout
    model: object  # .predict(X (n, d+1)) -> (n, n_outputs)
    value: object  # .predict(xi (n, d)) -> (n,)
    actions: np.ndarray
    reward: BoundReward
    gamma: float
    input_delay: int = 0  # samples between a decision and its application

    def __post_init__(self):
        self.actions = np.asarray(self.actions, dtype=float)
        if int(self.input_delay) != self.input_delay or self.input_delay < 0:
            raise ValueError(f"input_delay must be a whole number >= 0, got {self.input_delay!r}")
        self.input_delay = int(self.input_delay)

    def predict(self, xi: np.ndarray, u: np.ndarray) -> np.ndarray:
        """y_{k+1} (n, n_out) of the model for paired rows xi (n, d) and inputs u (n,)."""
        X = np.column_stack([xi, u])
        return np.asarray(self.model.predict(X), dtype=float).reshape(len(xi), -1)

    def ahead(self, xi: np.ndarray, pending: np.ndarray) -> np.ndarray:
        """xi_{k+d} from xi_k (n, d_xi) under the pending inputs u_k .. u_{k+d-1} (n, d), oldest first."""
        xi = np.atleast_2d(np.asarray(xi, dtype=float))
        pending = np.asarray(pending, dtype=float).reshape(len(xi), -1)
        for j in range(pending.shape[1]):
            xi = self.layout.next_regressor(xi, self.predict(xi, pending[:, j]), pending[:, j])
        return xi

    def objective(self, xi: np.ndarray, u: np.ndarray):
        """rho + gamma V(xi') for paired rows xi (n, d) and inputs u (n,); also y_{k+1}."""
        y_next = self.predict(xi, u)
        xi_next = self.layout.next_regressor(xi, y_next, u)
        q = self.reward(xi, u, y_next) + self.gamma * np.asarray(self.value.predict(xi_next), dtype=float)
        return np.where(np.isfinite(q), q, -np.inf), y_next

    def q_values(self, xi: np.ndarray):
        """Objective of every action for each regressor: (n, |U|), and y_{k+1} (n, |U|, n_out)."""
        xi = np.atleast_2d(np.asarray(xi, dtype=float))
        n, m = len(xi), len(self.actions)
        q, y_next = self.objective(np.repeat(xi, m, axis=0), np.tile(self.actions, n))
        return q.reshape(n, m), y_next.reshape(n, m, -1)

    def action_index(self, xi) -> np.ndarray:
        """Index of the best action per regressor (first one on ties); -1 if none is finite."""
        q, _ = self.q_values(xi)
        best = np.argmax(q, axis=1)
        best[~np.isfinite(q.max(axis=1))] = -1
        return best

    def action(self, xi) -> float:
        """u_k for one regressor vector (DESIGN.md's policy.action)."""
        j = int(self.action_index(xi)[0])
        if j < 0:
            raise FloatingPointError("no action has a finite value at this regressor")
        return float(self.actions[j])

    def refine(self, xi, j: int, iterations: int = 12) -> float:
        """Continuous u between the neighbours of action j, by golden-section search."""
        xi = np.atleast_2d(np.asarray(xi, dtype=float))
        lo = self.actions[max(j - 1, 0)]
        hi = self.actions[min(j + 1, len(self.actions) - 1)]
        best_u = float(self.actions[j])
        best_q = self.objective(xi, np.array([best_u]))[0][0]
        a, b = lo, hi
        c, d = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
        qc, qd = self.objective(np.repeat(xi, 2, axis=0), np.array([c, d]))[0]
        for _ in range(iterations):
            if qc >= qd:
                b, d, qd = d, c, qc
                c = b - _GOLDEN * (b - a)
                qc = self.objective(xi, np.array([c]))[0][0]
            else:
                a, c, qc = c, d, qd
                d = a + _GOLDEN * (b - a)
                qd = self.objective(xi, np.array([d]))[0][0]
        u, q = (c, qc) if qc >= qd else (d, qd)
        # Never worse than the discrete argmax on the same objective.
        return float(u) if q > best_q else best_u


def simulate_on_model(policy: GreedyPolicy, xi0: np.ndarray, horizon: int):
    """Closed loop of the policy on its own model, from many starts at once.

    Returns y (s, horizon+1, n_out) with y[:, 0] the start outputs, u (s, horizon)
    (the inputs applied), rewards (s, horizon). A start whose values all go
    non-finite keeps action 0's prediction and its reward counts as -inf, so a
    diverging V loses selection. With an input delay d the model plays the
    delayed plant: the first d inputs are 0 (at rest), then the decisions
    follow d steps late, each taken at the predicted xi_{k+d}.
    """
    xi = np.atleast_2d(np.asarray(xi0, dtype=float)).copy()
    s = len(xi)
    d = policy.input_delay
    cols = policy.layout.output_columns()
    ys = np.empty((s, horizon + 1, len(cols)))
    ys[:, 0] = xi[:, cols]
    us = np.empty((s, horizon))
    rs = np.empty((s, horizon))
    rows = np.arange(s)
    pending = np.zeros((s, d))
    for k in range(horizon):
        q, y_next = policy.q_values(policy.ahead(xi, pending) if d else xi)
        j = np.argmax(q, axis=1)
        ok = np.isfinite(q[rows, j])
        if d:
            u = pending[:, 0].copy()
            pending = np.column_stack([pending[:, 1:], policy.actions[j]])
            y = policy.predict(xi, u)
        else:
            u = policy.actions[j]
            y = y_next[rows, j]
        r = policy.reward(xi, u, y)
        rs[:, k] = np.where(np.isfinite(r) & ok, r, -np.inf)
        us[:, k] = u
        ys[:, k + 1] = y
        xi = policy.layout.next_regressor(xi, y, u)
    return ys, us, rs
