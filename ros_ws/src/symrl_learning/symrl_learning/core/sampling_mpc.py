"""A reference return for plants whose state is too big for the grid of optimal.py: a sampling
model-predictive controller given the true model. No ROS.

The cart-pole's state has four dimensions; a DP grid fine enough to balance the pole is beyond this
machine. Instead, on every step, for every start at once, candidate plans of H actions from the task's
action set are rolled out on the plant's own dynamics (its RK4 step, ``optimal.vector_step``) and
scored by the task's reward (the learn config's, the same ``rho`` the evaluation sums); the first action
of the best plan is applied to the exact plant, and the plan, shifted by one, is the seed of the next
step's candidates (warm start). Candidates: the shifted plan, mutations of it (each action moved one step
up or down the action set with probability ``mutate``), and plans of actions held for ``hold`` steps drawn at random.

What it gives: the return of a controller that really runs on the plant, so a lower bound on the
optimal return (an upper bound on the optimum's cost). How close it is: more candidates and a longer
horizon raise it; ``bench_cartpole.py`` prints it for two settings side by side.

Why by hand: the loop is a few array lines over symrl_plants' own step; the MPC packages on the
registries (do-mpc, acados) are gradient-based on continuous inputs and need a CasADi model of the plant.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from symrl_learning.core.narx import NarxLayout
from symrl_learning.core.optimal import vector_step
from symrl_learning.core.rollout import rewards_along


@dataclass(frozen=True)
class SamplingMpc:
    horizon: int = 30  # steps each plan looks ahead
    n_mutations: int = 96  # mutated copies of the running plan per step
    n_random: int = 96  # fresh random plans per step
    mutate: float = 0.15  # per action, the chance a mutation redraws it
    hold: int = 5  # a fresh plan's actions are held this many steps
    planner_substeps: int | None = None  # RK4 sub-steps of the plans' model (None: the plant's own)
    seed: int = 0

    def __post_init__(self):
        if self.horizon < 1 or self.n_mutations < 0 or self.n_random < 1 or self.hold < 1:
            raise ValueError(f"sampling MPC: needs horizon, hold, n_random >= 1 and n_mutations >= 0, got {self}")
        if not 0.0 <= self.mutate <= 1.0:
            raise ValueError(f"sampling MPC: mutate must lie in [0, 1], got {self.mutate}")


@dataclass
class MpcRuns:
    y: np.ndarray  # (starts, N + 1, outputs)
    u: np.ndarray  # (starts, N)
    states: np.ndarray  # (starts, N + 1, n_state)
    returns: np.ndarray  # per start: the sum of rho over the run (rewards_along)

    @property
    def mean_return(self) -> float:
        return float(np.mean(self.returns))


def _plan_rewards(plant, planner, reward, layout: NarxLayout, x, y_prev, u_prev, plans, actions):
    """Sum of rho along each plan from states x (n_state, n); plans (n, H) action indices."""
    n, horizon = plans.shape
    total = np.zeros(n)
    y = _outputs(plant, x)
    for k in range(horizon):
        u = actions[plans[:, k]]
        x = vector_step(planner, x, u)
        y_next = _outputs(plant, x)
        total += reward(_regressor(layout, y, y_prev, u_prev), u, y_next)
        y_prev, y, u_prev = y, y_next, u
    return total


def _outputs(plant, x: np.ndarray) -> np.ndarray:
    return x[list(plant.output_index)].T  # (n, outputs)


def _regressor(layout: NarxLayout, y, y_prev, u_prev) -> np.ndarray:
    """xi_k from the current and the previous outputs (older lags: the previous) and the last input."""
    cols = []
    for i in range(len(layout.outputs)):
        cols += [y[:, i]] + [y_prev[:, i]] * (layout.ny - 1)
    cols += [u_prev] * (layout.nu - 1)
    return np.column_stack(cols)


def run_mpc(plant, reward, layout: NarxLayout, actions, starts, n_steps: int, mpc: SamplingMpc = SamplingMpc(),
            progress=None) -> MpcRuns:
    """The sampling MPC on ``plant`` (a symrl_plants model) from each start (its full state) for n_steps;
    ``reward`` a BoundReward on ``layout`` (whose outputs are the plant's). Returns judged as evaluation
    judges a run: rewards_along the outputs and inputs, the plant at rest at its start before it."""
    actions = np.asarray(actions, dtype=float)
    rng = np.random.default_rng(mpc.seed)
    planner = plant if mpc.planner_substeps is None else replace(plant, substeps=mpc.planner_substeps)
    x = np.array([plant.check_state(s) for s in starts]).T  # (n_state, S)
    s = x.shape[1]
    plan = np.full((s, mpc.horizon), int(np.argmin(np.abs(actions))))  # start from the smallest push
    y_prev, u_prev = _outputs(plant, x), np.zeros(s)
    states, us = [x.T.copy()], []
    c = 1 + mpc.n_mutations + mpc.n_random
    for k in range(n_steps):
        mutants = np.repeat(plan[:, None], mpc.n_mutations, axis=1)
        # A mutation moves each action, with probability ``mutate``, one step up or down the action set:
        # balancing wants small corrections of the plan, not fresh draws.
        nudge = (rng.random(mutants.shape) < mpc.mutate) * rng.choice((-1, 1), mutants.shape)
        mutants = np.clip(mutants + nudge, 0, len(actions) - 1)
        blocks = -(-mpc.horizon // mpc.hold)
        fresh = np.repeat(rng.integers(0, len(actions), (s, mpc.n_random, blocks)), mpc.hold, axis=2)
        cand = np.concatenate([plan[:, None], mutants, fresh[:, :, :mpc.horizon]], axis=1)  # (S, C, H)
        flat = cand.reshape(s * c, mpc.horizon)
        score = _plan_rewards(plant, planner, reward, layout, np.repeat(x, c, axis=1),
                              np.repeat(y_prev, c, axis=0), np.repeat(u_prev, c), flat, actions).reshape(s, c)
        best = cand[np.arange(s), np.argmax(score, axis=1)]
        u = actions[best[:, 0]]
        y_prev = _outputs(plant, x)
        x = np.array([plant.step(row, v) for row, v in zip(x.T, u)]).T  # the exact plant, row by row
        u_prev = u
        plan = np.concatenate([best[:, 1:], best[:, -1:]], axis=1)
        states.append(x.T.copy())
        us.append(u)
        if progress is not None:
            progress(k + 1)
    states = np.stack(states, axis=1)
    y = states[:, :, list(plant.output_index)]
    u = np.stack(us, axis=1)
    return MpcRuns(y, u, states, rewards_along(reward, layout, y, u).sum(axis=1))
