"""The greedy policy of a V-function on a NARX model (eq. 7 of the paper), and the
decision rule a controller applies on every sample. No ROS.

    u_k = argmax_{u in U} [ rho(xi_k, u, f(xi_k, u)) + gamma V(xi'_{k+1}(u)) ]

with xi'_{k+1}(u) the regressor shifted by the model's prediction f(xi_k, u)
and u. On a plant with an actuation delay of d samples (a decision at k is
applied from k+d on), the rule is applied at xi_{k+d}, predicted by the model
under the d inputs already sent and not yet applied: with an exact model this
is the undelayed optimum, shifted by d. Everything is vectorised over U and
over many regressors at once. ``refine`` adds the optional continuous step: a
bounded 1-D golden-section search for u between the argmax's neighbouring
actions, on the same objective.

``decide`` is the one decision rule: the policy node runs it on every
measurement and every closed loop of the stack (rollout.py) runs it too, so a
lockstep run over ROS and a pure run give the same trajectory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from symrl_learning.core.narx import NarxLayout
from symrl_learning.core.reward import BoundReward
from symrl_learning.core.window import RegressorWindow

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def transition(layout: NarxLayout, model, reward: BoundReward, xi: np.ndarray, u: np.ndarray):
    """One model step for paired rows xi (n, d) and inputs u (n,): y_{k+1} (n, n_out), xi_{k+1}, rho."""
    y_next = np.asarray(model.predict(np.column_stack([xi, u])), dtype=float).reshape(len(xi), -1)
    return y_next, layout.next_regressor(xi, y_next, u), reward(xi, u, y_next)


def q_value(rewards: np.ndarray, v_next: np.ndarray, gamma: float) -> np.ndarray:
    """rho + gamma V(xi'); a non-finite value counts as -inf (never the best)."""
    q = rewards + gamma * np.asarray(v_next, dtype=float)
    return np.where(np.isfinite(q), q, -np.inf)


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
        y_next, xi_next, r = transition(self.layout, self.model, self.reward, xi, u)
        return q_value(r, self.value.predict(xi_next), self.gamma), y_next

    def q_values(self, xi: np.ndarray):
        """Objective of every action for each regressor: (n, |U|), and y_{k+1} (n, |U|, n_out)."""
        xi = np.atleast_2d(np.asarray(xi, dtype=float))
        n, m = len(xi), len(self.actions)
        q, y_next = self.objective(np.repeat(xi, m, axis=0), np.tile(self.actions, n))
        return q.reshape(n, m), y_next.reshape(n, m, -1)

    def best(self, xi):
        """Index of the best action per regressor (first one on ties; -1 if none is finite) and its value."""
        q, _ = self.q_values(xi)
        j = np.argmax(q, axis=1)
        q_best = q[np.arange(len(q)), j]
        j[~np.isfinite(q_best)] = -1
        return j, q_best

    def action(self, xi) -> float:
        """u_k for one regressor vector (DESIGN.md's policy.action)."""
        j = int(self.best(xi)[0][0])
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


@dataclass(frozen=True)
class Decisions:
    """What a controller sends for each row of its window."""

    u: np.ndarray  # (n,) the input to send
    action_index: np.ndarray  # (n,) index into the action set; -1: not from it (safe input, refined)
    value: np.ndarray  # (n,) the objective of the chosen u; nan for a safe input
    safe: np.ndarray  # (n,) True: the window was not full, or no action had a finite value


def decide(policy: GreedyPolicy, window: RegressorWindow, safe_input: float = 0.0, refine: bool = False) -> Decisions:
    """The decision for the window's newest samples; it is recorded in the window as sent."""
    n = window.batch
    if not window.full:
        d = Decisions(np.full(n, float(safe_input)), np.full(n, -1), np.full(n, np.nan), np.ones(n, dtype=bool))
    else:
        xi = window.regressor()
        if window.input_delay:
            xi = policy.ahead(xi, window.pending_inputs())
        j, q = policy.best(xi)
        safe = j < 0
        u = np.where(safe, float(safe_input), policy.actions[np.maximum(j, 0)])
        value = np.where(safe, np.nan, q)
        index = j.copy()
        if refine:
            for r in np.flatnonzero(~safe):
                u_r = policy.refine(xi[r], int(j[r]))
                if u_r != policy.actions[j[r]]:
                    u[r], index[r] = u_r, -1
                    value[r] = policy.objective(xi[r : r + 1], np.array([u_r]))[0][0]
        d = Decisions(u, index, value, safe)
    window.sent(d.u)
    return d


@dataclass(frozen=True)
class Greedy:
    """The greedy policy as a controller for rollout.py (what the policy node runs)."""

    policy: GreedyPolicy
    safe_input: float = 0.0
    refine: bool = False

    @property
    def layout(self) -> NarxLayout:
        return self.policy.layout

    @property
    def input_delay(self) -> int:
        return self.policy.input_delay

    def decide(self, window: RegressorWindow) -> Decisions:
        return decide(self.policy, window, self.safe_input, self.refine)
