"""The controller's decision rule and the pure closed-loop engine. No ROS.

``decide`` is what the policy node runs on every measurement; ``run_physical``
runs the same rule against the physical dynamics, so a lockstep run over ROS
and a pure run give the same trajectory. ``metrics`` turns a run into the
figures the evaluation prints.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from symrl_learning.greedy import GreedyPolicy
from symrl_learning.window import RegressorWindow


@dataclass(frozen=True)
class Decision:
    u: float
    action_index: int  # -1: not from the discrete set (safe input, refined)
    value: float  # the objective of the chosen u; nan for a safe input
    safe: bool  # True: the window was not full (or no action was finite)


def decide(policy: GreedyPolicy, window: RegressorWindow, safe_u: float = 0.0, refine: bool = False) -> Decision:
    """The decision for the window's newest sample; it is recorded in the window as sent."""
    d = _decide(policy, window, safe_u, refine)
    window.sent(d.u)
    return d


def _decide(policy, window, safe_u, refine) -> Decision:
    if not window.full:
        return Decision(float(safe_u), -1, float("nan"), True)
    xi = window.regressor()
    if window.input_delay:
        xi = policy.ahead(xi[None], window.pending_inputs()[None])[0]
    q, _ = policy.q_values(xi)
    j = int(np.argmax(q[0]))
    if not np.isfinite(q[0, j]):
        return Decision(float(safe_u), -1, float("nan"), True)
    if refine:
        u = policy.refine(xi, j)
        if u != policy.actions[j]:
            return Decision(u, -1, float(policy.objective(xi[None], np.array([u]))[0][0]), False)
    return Decision(float(policy.actions[j]), j, float(q[0, j]), False)


@dataclass
class Run:
    """One closed-loop run: y_0..y_N, u_0..u_{N-1} (applied), rewards."""

    t: np.ndarray
    y: np.ndarray  # (N+1, n_outputs)
    u: np.ndarray  # (N,)
    state: np.ndarray  # (N+1, n_states); physical runs only


def run_physical(plant, policy: GreedyPolicy, x0, n_steps: int, safe_u: float = 0.0, refine: bool = False,
                 plant_delay: int = 0) -> Run:
    """The policy on the physical dynamics, as the policy node would drive it.

    plant_delay: the plant applies each input that many samples late (a rig's
    actuation delay; 0 before the first decision arrives), as the emulator does.
    """
    window = RegressorWindow.for_policy(policy)
    x = plant.check_state(x0)
    states, ys, us = [x], [plant.output(x)], []
    on_the_way = deque([0.0] * plant_delay)
    u_applied = 0.0
    for k in range(n_steps):
        window.push(k, ys[-1], u_applied)
        on_the_way.append(plant.saturate(decide(policy, window, safe_u, refine).u))
        u_applied = on_the_way.popleft()
        x = plant.step(x, u_applied)
        states.append(x)
        ys.append(plant.output(x))
        us.append(u_applied)
    return Run(np.arange(n_steps + 1) * plant.ts, np.array(ys), np.array(us), np.array(states))


@dataclass(frozen=True)
class Metrics:
    settle_time: float | None  # first t after which |y - ref| < tol to the end; None: never
    steady_state_error: float  # mean |y - ref| over the last fifth of the run
    cumulative_reward: float  # sum of rho over the run (undiscounted)


def metrics(run: Run, output_index: int, reference: float, tolerance: float, rewards: np.ndarray) -> Metrics:
    err = np.abs(run.y[:, output_index] - reference)
    outside = np.flatnonzero(err >= tolerance)
    if len(outside) == 0:
        settle = 0.0
    elif outside[-1] == len(err) - 1:
        settle = None
    else:
        settle = float(run.t[outside[-1] + 1])
    tail = err[-max(1, len(err) // 5) :]
    return Metrics(settle, float(tail.mean()), float(np.sum(rewards)))


def run_rewards(policy: GreedyPolicy, run: Run) -> np.ndarray:
    """rho(xi_k, u_k, y_{k+1}) along a run, with xi_k at rest before the window fills."""
    lay = policy.layout
    window = RegressorWindow(lay)
    xis = []
    for k in range(len(run.u)):
        window.push(k, run.y[k], run.u[k - 1] if k else 0.0)
        xis.append(window.regressor() if window.full else lay.at_rest(run.y[k]))
    return policy.reward(np.array(xis), run.u, run.y[1:])
