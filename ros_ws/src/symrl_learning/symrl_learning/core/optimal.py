"""The optimal return of a task on a simulated plant, by dynamic programming on a grid of its true state. No ROS.

symrl learns from input-output data only; this is the other end: the plant's
own state (angle, velocity) and its exact step, the same action set and the
same reward. Finite-horizon, undiscounted, as the evaluation counts reward
(the sum of rho over the run's N steps, pipeline/evaluation.py):

    J_0 = 0,   J_t(s) = max_u [ rho(s, u) + J_{t-1}(f(s, u)) ],

with f the plant's Ts step (RK4, its substeps, zero-order hold) and J_{t-1}
interpolated bilinearly on the grid (periodic in the angle). The grid's
greedy policy is then run on the exact plant from each start, so the figure
reported is a return the plant really gives: a lower bound on the optimum
that closes on it as the grid gets finer (``OptimalRuns.bound`` is the grid's
own estimate, J_N at the starts, for comparison).

Why by hand: the grid DP is a dozen array lines; no maintained package
does finite-horizon DP on an interpolated grid of an arbitrary ODE.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from symrl_learning.core.reward import QuadraticReward, wrap
from symrl_plants.dynamics import Plant, rk4_step


@dataclass(frozen=True)
class Grid:
    """Angle in [0, 2 pi) (periodic), velocity in [-v_max, v_max]."""

    n_angle: int = 360
    n_velocity: int = 241
    v_max: float = 30.0

    def __post_init__(self):
        if self.n_angle < 4 or self.n_velocity < 3 or not self.v_max > 0:
            raise ValueError(f"grid: needs n_angle >= 4, n_velocity >= 3 and v_max > 0, got {self}")

    @property
    def angles(self) -> np.ndarray:
        return np.arange(self.n_angle) * (2 * math.pi / self.n_angle)

    @property
    def velocities(self) -> np.ndarray:
        return np.linspace(-self.v_max, self.v_max, self.n_velocity)

    def points(self) -> np.ndarray:
        """Every grid state, (2, n_angle * n_velocity), angle-major."""
        a, v = np.meshgrid(self.angles, self.velocities, indexing="ij")
        return np.stack([a.ravel(), v.ravel()])

    def corners(self, states: np.ndarray):
        """Bilinear interpolation of grid values at states (2, n): the 4 flat indices and weights, (4, n) each.

        The angle wraps; a velocity beyond the grid is clamped to its edge (the value there stands for it)."""
        da = 2 * math.pi / self.n_angle
        fa = np.mod(states[0], 2 * math.pi) / da
        ia = np.floor(fa).astype(np.int64)
        ta = fa - ia
        ia %= self.n_angle
        ja = (ia + 1) % self.n_angle
        dv = 2 * self.v_max / (self.n_velocity - 1)
        fv = (np.clip(states[1], -self.v_max, self.v_max) + self.v_max) / dv
        iv = np.minimum(np.floor(fv).astype(np.int64), self.n_velocity - 2)
        tv = fv - iv
        nv = self.n_velocity
        idx = np.stack([ia * nv + iv, ia * nv + iv + 1, ja * nv + iv, ja * nv + iv + 1])
        w = np.stack([(1 - ta) * (1 - tv), (1 - ta) * tv, ta * (1 - tv), ta * tv])
        return idx, w


def state_reward(reward: QuadraticReward, angle_output: str):
    """rho(s, u) of a reward on the current sample with error and input terms only, as (angle, u) -> array."""
    if reward.on != "current":
        raise ValueError("optimal: the reward must be on the current sample (on: current): "
                         "rho then depends on the state and u only")
    for t in reward.terms:
        if t.kind == "difference":
            raise ValueError("optimal: a difference term needs y[k-1], which is not part of the plant's state")
        if t.kind == "error" and t.output != angle_output:
            raise ValueError(f"optimal: the error term on {t.output!r} is not the angle {angle_output!r}")
    if angle_output not in reward.angles:
        raise ValueError(f"optimal: the grid is periodic in {angle_output!r}, so the reward must wrap it "
                         f"(the learn config's angles: [{angle_output}])")

    def rho(angle, u):
        total = 0.0
        for t in reward.terms:
            if t.kind == "input":
                total = total + t.weight * np.asarray(u, dtype=float) ** 2
            else:
                total = total + t.weight * wrap(np.asarray(angle, dtype=float) - t.reference) ** 2
        return -total

    return rho


def vector_step(plant, states: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The plant's Ts step for many states (n_state, n) at once: the same RK4 sub-steps as ``Plant.step``."""
    u = np.clip(np.asarray(u, dtype=float), plant.u_min, plant.u_max)
    h = plant.ts / plant.substeps
    x = np.asarray(states, dtype=float)
    for _ in range(plant.substeps):
        x = plant.constrain(rk4_step(plant.deriv, x, u, h))
    return x


@dataclass
class OptimalRuns:
    returns: np.ndarray  # per start: the sum of rho over the run, the grid policy on the exact plant
    bound: np.ndarray  # per start: J_N interpolated at the start (the grid's own estimate)
    states: np.ndarray  # (starts, N + 1, 2)
    u: np.ndarray  # (starts, N)

    @property
    def mean_return(self) -> float:
        return float(np.mean(self.returns))


class GridOptimum:
    """The DP tables J_0 .. J_{N + tail} of a task on a grid, and the runs of their greedy policy.

    ``tail``: the policy plans ``tail`` steps past the run's end. A policy that knows the run ends
    stops caring in its last steps (the last input moves only y_N, which no reward counts); with the
    tail it holds to the end as a controller that keeps running would, for a return lower than the
    finite-horizon optimum by what the last steps' indifference was worth (nothing, to the digits shown).

    ``plant``: a symrl_plants model whose state is (angle, velocity) and whose first state is measured
    (the arm); ``reward`` must be state-only on the current sample (``state_reward``)."""

    def __init__(self, plant, reward: QuadraticReward, actions, n_steps: int, grid: Grid = Grid(), tail: int = 40):
        if len(plant.state_names) != 2 or plant.output_index != (0,):
            raise ValueError(f"optimal: needs a plant with state (angle, velocity) and the angle measured; "
                             f"{plant.name} has {list(plant.state_names)}")
        if type(plant).constrain is not Plant.constrain:
            raise ValueError(f"optimal: {plant.name} constrains its state; the grid step does not")
        self.plant, self.grid, self.n_steps, self.tail = plant, grid, int(n_steps), int(tail)
        self.rho = state_reward(reward, plant.output_names[0])
        self.actions = np.asarray(actions, dtype=float)
        pts = grid.points()
        n_pts, m = pts.shape[1], len(self.actions)
        # Every grid state under every action, once: the corners and weights of its next state.
        idx, w = grid.corners(vector_step(plant, np.repeat(pts, m, axis=1), np.tile(self.actions, n_pts)))
        r_grid = self.rho(np.repeat(pts[0], m), np.tile(self.actions, n_pts)).reshape(n_pts, m)
        J = np.zeros(n_pts)
        self.tables = [J]  # J_t = the best sum over t steps to go
        for _ in range(self.n_steps + self.tail):
            J = (r_grid + np.einsum("kn,kn->n", w, J[idx]).reshape(n_pts, m)).max(axis=1)
            self.tables.append(J)

    def at(self, t: int, states: np.ndarray) -> np.ndarray:
        """J_t interpolated at states (2, n)."""
        idx, w = self.grid.corners(states)
        return np.einsum("kn,kn->n", w, self.tables[t][idx])

    def runs(self, starts, wait: int = 0, safe_input: float = 0.0) -> OptimalRuns:
        """The greedy (time-varying) policy from each start on the exact plant for N steps.

        ``wait``: the first ``wait`` inputs are ``safe_input``, as a NARX controller's are while its window
        fills from the first samples (the policy node after a reset, and the evaluation: max(ny, nu) - 1
        samples, plus its input delay); the optimum a controller that must wait can reach."""
        n, m, rho = self.n_steps, len(self.actions), self.rho
        x = np.asarray(starts, dtype=float).T.copy()
        s = x.shape[1]
        bound = self.at(n, x)  # no tail: the N-step optimum
        xs, us, total = [x.T.copy()], [], np.zeros(s)
        for k in range(n):
            # One step ahead on the exact plant, the rest from the grid: J at each action's next state.
            cand = vector_step(self.plant, np.repeat(x, m, axis=1), np.tile(self.actions, s))
            q = (rho(np.repeat(x[0], m), np.tile(self.actions, s))
                 + self.at(n + self.tail - k - 1, cand)).reshape(s, m)
            u = self.actions[np.argmax(q, axis=1)] if k >= wait else np.full(s, float(safe_input))
            total += rho(x[0], u)
            x = vector_step(self.plant, x, u)
            xs.append(x.T.copy())
            us.append(u)
        return OptimalRuns(total, bound, np.stack(xs, axis=1), np.stack(us, axis=1))
