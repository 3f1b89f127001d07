"""Closed loops: a controller on a plant from many starts at once. No ROS.

One loop serves every closed loop of the stack: selection (the greedy policy
on its own symbolic model, from starts at rest), evaluation (on the physical
dynamics, as the policy node would drive them) and comparisons (the hopper's
eq. 13 heuristic). On every step the plant's outputs and the input it applied
go into a RegressorWindow, the controller decides from the window (policy.py's
``decide`` for the greedy policy, the same rule the policy node runs), and the
plant applies the decision ``plant_delay`` samples later (a rig's actuation
delay; 0 until the first decision arrives).

Plants: ``ModelPlant`` (the symbolic model; its state is the regressor) and
``PhysicalPlant`` (a simulation model of symrl_plants, stepped row by row).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from symrl_learning.core.narx import NarxLayout
from symrl_learning.core.window import RegressorWindow


@dataclass
class Rollout:
    """Closed-loop runs from s starts: y_0..y_N, the inputs u_0..u_{N-1} applied."""

    t: np.ndarray  # (N+1,)
    y: np.ndarray  # (s, N+1, n_outputs)
    u: np.ndarray  # (s, N)
    state: np.ndarray | None  # (s, N+1, n_states); physical plants only
    failed: np.ndarray  # (s, N): the window was full and no action had a finite value

    def __len__(self) -> int:
        return len(self.y)


class ModelPlant:
    """The symbolic process model as the plant: its state is the regressor xi_k.

    ``name``: the plant it models (evaluation.judge reads that plant's criterion)."""

    def __init__(self, layout: NarxLayout, model, ts: float = 1.0, name: str = ""):
        self.layout, self.model, self.ts, self.name = layout, model, ts, name

    def start(self, initial_outputs) -> np.ndarray:
        """At rest at each start's outputs under u = 0."""
        return np.array([self.layout.at_rest(y) for y in initial_outputs]).reshape(len(initial_outputs), -1)

    def output(self, xi: np.ndarray) -> np.ndarray:
        return xi[:, self.layout.output_columns()]

    def saturate(self, u: np.ndarray) -> np.ndarray:
        return u

    def step(self, xi: np.ndarray, u: np.ndarray) -> np.ndarray:
        y = np.asarray(self.model.predict(np.column_stack([xi, u])), dtype=float).reshape(len(xi), -1)
        return self.layout.next_regressor(xi, y, u)


class PhysicalPlant:
    """A simulation model of symrl_plants (a ``Plant``: check_state, output,
    saturate, step and ts), one row per start."""

    def __init__(self, plant):
        self.plant, self.ts = plant, plant.ts

    def start(self, states) -> np.ndarray:
        return np.array([self.plant.check_state(x) for x in states])

    def output(self, x: np.ndarray) -> np.ndarray:
        return np.array([self.plant.output(row) for row in x])

    def saturate(self, u: np.ndarray) -> np.ndarray:
        return np.array([self.plant.saturate(v) for v in u])

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.array([self.plant.step(row, v) for row, v in zip(x, u)])


def rollout(plant, controller, starts, n_steps: int, plant_delay: int = 0, start_at_rest: bool = False,
            keep_state: bool = True) -> Rollout:
    """``controller`` (layout, input_delay, decide(window)) on ``plant`` from each start for n_steps.

    start_at_rest: the window starts full, as if each plant had rested at its start
    (selection, and a policy node with ``start_at_rest``); otherwise it fills from
    the first samples, as the policy node's does after a reset by default, and the
    controller sends its safe input meanwhile.
    """
    x = plant.start(starts)
    s = len(x)
    window = RegressorWindow(controller.layout, controller.input_delay, batch=s, start_at_rest=start_at_rest)
    y = plant.output(x)
    ys = np.empty((s, n_steps + 1, y.shape[1]))
    ys[:, 0] = y
    us = np.empty((s, n_steps))
    failed = np.zeros((s, n_steps), dtype=bool)
    states = [x] if keep_state else None
    on_the_way = deque([np.zeros(s)] * plant_delay)
    u_applied = np.zeros(s)
    for k in range(n_steps):
        window.push(k, y, u_applied)
        full = window.full
        d = controller.decide(window)
        failed[:, k] = d.safe & full
        on_the_way.append(plant.saturate(d.u))
        u_applied = on_the_way.popleft()
        x = plant.step(x, u_applied)
        y = plant.output(x)
        ys[:, k + 1] = y
        us[:, k] = u_applied
        if keep_state:
            states.append(x)
    return Rollout(np.arange(n_steps + 1) * plant.ts, ys, us,
                   np.stack(states, axis=1) if keep_state else None, failed)


def rewards_along(reward, layout: NarxLayout, y: np.ndarray, u: np.ndarray) -> np.ndarray:
    """rho(xi_k, u_k, y_{k+1}) along runs y (s, N+1, n_out), u (s, N); before the start: at rest at y_0 under 0.

    Works for any record of a closed loop (a rollout, or a run read back from ROS).
    """
    y = np.asarray(y, dtype=float)
    u = np.asarray(u, dtype=float)
    s, n = u.shape
    pad = max(layout.ny, layout.nu) - 1
    y_pad = np.concatenate([np.repeat(y[:, :1], pad, axis=1), y], axis=1)  # y_pad[:, pad + k] = y_k
    u_pad = np.concatenate([np.zeros((s, pad)), u], axis=1)  # u_pad[:, pad + k] = u_k
    cols = [y_pad[:, pad - j : pad - j + n, i] for i in range(len(layout.outputs)) for j in range(layout.ny)]
    cols += [u_pad[:, pad - j : pad - j + n] for j in range(1, layout.nu)]
    xi = np.stack(cols, axis=-1).reshape(s * n, -1)
    return np.asarray(reward(xi, u.reshape(-1), y[:, 1:].reshape(s * n, -1)), dtype=float).reshape(s, n)
