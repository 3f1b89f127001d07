"""Symbolic value iteration against a closed-form optimum, and the greedy policy maths."""

import numpy as np
import pytest

from symrl_learning.core.model import SymbolicModel
from symrl_learning.core.narx import NarxLayout
from symrl_learning.core.policy import Greedy, GreedyPolicy
from symrl_learning.core.reward import QuadraticTracking
from symrl_learning.core.rollout import ModelPlant, rewards_along, rollout
from symrl_learning.core.vi import bellman_targets, controller_returns, return_horizon, transitions, value_iteration
from symrl_learning.sngp import SNGPRegressor, SymbolicExpression, parse

A, B, Q, R, GAMMA = 0.9, 0.5, 1.0, 0.1, 0.9


def linear_model(a=A, b=B):
    """y_{k+1} = a y_k + b u_k as a symbolic model file would hold it."""
    layout = NarxLayout(("y",), 1, 1)
    expr = SymbolicExpression((parse("x0"), parse("x1")), (a, b), 0.0, layout.columns)
    return SymbolicModel(layout, {"y": SymbolicExpression.from_dict(expr.to_dict())})


def riccati(a=A, b=B, q=Q, r=R, gamma=GAMMA):
    """P of V*(y) = -P y^2 for rho = -(q y_k^2 + r u_k^2), discount gamma."""
    p = 0.0
    for _ in range(10_000):
        p = q + gamma * a * a * p - (gamma * a * b * p) ** 2 / (r + gamma * b * b * p)
    return p


@pytest.mark.slow
def test_value_iteration_converges_to_the_lqr_value():
    layout = NarxLayout(("y",), 1, 1)
    model = linear_model()
    reward = QuadraticTracking("y", 0.0, weight=Q, input_weight=R).bind(layout)
    grid = np.linspace(-1.0, 1.0, 201)[:, None]
    actions = np.linspace(-2.0, 2.0, 401)  # fine: the discrete argmax ~ the continuous one
    tr = transitions(model, layout, grid, actions, reward)
    reg = SNGPRegressor(population_size=100, n_generations=200, epoch_length=200, n_climbs=1, warm_start=True,
                        function_set=("*", "+", "-", "square"), random_state=3, variable_names=["y[k]"])

    def fit_next(x, targets, j):
        reg.fit(x, targets)  # warm: from the last iteration's population
        return SymbolicExpression.from_dict(reg.to_dict())

    values = [v for _, v, _ in value_iteration(tr, GAMMA, 80, fit_next)]
    assert len(values) == 81  # V_0 = 0 and one per iteration
    v_star = -riccati() * grid[:, 0] ** 2
    err = np.abs(values[-1].predict(grid) - v_star).max()
    # Stated tolerance: 0.1 % of the largest |V*| on the grid (measured: 3e-5 relative;
    # the 0.01-wide action grid and SNGP's fit of -P y^2 leave that much).
    print(f"\nLQR: P = {riccati():.6f}, max |V_80 - V*| = {err:.2e} (max |V*| = {np.abs(v_star).max():.3f})")
    assert err < 1e-3 * np.abs(v_star).max()
    # From V_0 = 0 (error max |V*|) it came down by orders of magnitude.
    assert np.abs(values[0].predict(grid) - v_star).max() > 100 * err


def test_bellman_targets_are_the_max_over_actions():
    layout = NarxLayout(("y",), 1, 1)
    reward = QuadraticTracking("y", 0.5, input_weight=0.2, on="next").bind(layout)
    xi = np.array([[0.0], [1.0]])
    actions = np.array([-1.0, 0.0, 1.0])
    tr = transitions(linear_model(), layout, xi, actions, reward)
    v_next = np.arange(6.0)
    t = bellman_targets(tr, v_next, 0.5)
    for i, y in enumerate(xi[:, 0]):
        q = [-(0.5 - (A * y + B * u)) ** 2 - 0.2 * u * u + 0.5 * v_next[i * 3 + j] for j, u in enumerate(actions)]
        assert t[i] == pytest.approx(max(q))


def test_greedy_policy_is_the_argmax_and_refinement_never_worse():
    layout = NarxLayout(("y",), 1, 1)
    reward = QuadraticTracking("y", 0.0, input_weight=R).bind(layout)
    p = riccati()
    v_expr = SymbolicExpression((parse("square(x0)"),), (-p,), 0.0, ("y[k]",))
    policy = GreedyPolicy(layout, linear_model(), v_expr, np.arange(-2.0, 2.01, 0.5), reward, GAMMA)
    y = 0.8
    q = [-(y * y + R * u * u) + GAMMA * -p * (A * y + B * u) ** 2 for u in policy.actions]
    assert policy.action([y]) == policy.actions[int(np.argmax(q))]
    u_opt = -GAMMA * p * A * B * y / (R + GAMMA * p * B * B)
    j = int(policy.best([[y]])[0][0])
    u_ref = policy.refine(np.array([y]), j)
    assert abs(u_ref - u_opt) < abs(policy.actions[j] - u_opt)
    assert abs(u_ref - u_opt) < 1e-3
    # Closed loop on the model, vectorised over starts: y shrinks to 0 from both sides.
    run = rollout(ModelPlant(layout, policy.model), Greedy(policy), [[1.0], [-1.0]], 30, start_at_rest=True)
    rs = rewards_along(reward, layout, run.y, run.u)
    assert np.all(np.abs(run.y[:, -1, 0]) < 0.05) and np.all(rs <= 0)


def test_values_off_the_data_are_clipped_to_the_possible_returns():
    """A V that extrapolates upward beyond the data cannot pull the targets above max rho / (1 - gamma)."""
    layout = NarxLayout(("y",), 1, 1)
    reward = QuadraticTracking("y", 0.0).bind(layout)  # rho <= 0: no return is positive
    xi = np.linspace(-1.0, 1.0, 21)[:, None]
    tr = transitions(linear_model(a=1.5, b=0.0), layout, xi, np.array([0.0]), reward)

    class Extrapolating:  # exact on the data, +1e6 outside it
        def predict(self, x):
            return np.where(np.abs(x[:, 0]) <= 1.0, -x[:, 0] ** 2, 1e6)

    seen = []
    values = list(value_iteration(tr, 0.9, 3, lambda x, t, j: seen.append(t.copy()) or Extrapolating()))
    assert max(t.max() for t in seen) <= 0.0
    unclipped = []
    list(value_iteration(tr, 0.9, 3, lambda x, t, j: unclipped.append(t.copy()) or Extrapolating(), clip=False))
    assert max(t.max() for t in unclipped) > 1e5  # what the clip prevents
    assert len(values) == 4


def test_a_warm_start_begins_at_the_given_v():
    """v_start is V_0: yielded first, and the first targets are the Bellman backup of it, not of 0."""
    layout = NarxLayout(("y",), 1, 1)
    reward = QuadraticTracking("y", 0.0).bind(layout)
    xi = np.linspace(-1.0, 1.0, 21)[:, None]
    tr = transitions(linear_model(), layout, xi, np.array([-1.0, 0.0, 1.0]), reward)

    class Quadratic:
        def predict(self, x):
            return -2.0 * x[:, 0] ** 2

    start = Quadratic()
    seen = []
    values = list(value_iteration(tr, 0.9, 1, lambda x, t, j: seen.append(t.copy()) or start, v_start=start))
    assert values[0][1] is start
    np.testing.assert_allclose(seen[0], bellman_targets(tr, start.predict(tr.xi_next), 0.9))
    cold = []
    list(value_iteration(tr, 0.9, 1, lambda x, t, j: cold.append(t.copy()) or start))
    np.testing.assert_allclose(cold[0], tr.rewards.max(axis=1))  # from V_0 = 0
    assert not np.allclose(seen[0], cold[0])


def test_a_controllers_returns_are_its_discounted_sum_on_the_model():
    """value.start baseline's targets: under u = -K y the linear model's return is a geometric sum in closed form."""
    layout = NarxLayout(("y",), 1, 1)
    reward = QuadraticTracking("y", 0.0, weight=Q, input_weight=R).bind(layout)
    gain, n = 0.6, 40
    c = A - B * gain  # the closed loop: y_{k+1} = c y_k
    y0 = np.linspace(-2.0, 2.0, 9)
    g = controller_returns(linear_model(), layout, reward, lambda xi: -gain * xi[:, 0], y0[:, None], GAMMA, n)
    ratio = GAMMA * c * c
    expect = -(Q + R * gain**2) * y0**2 * (1 - ratio**n) / (1 - ratio)
    np.testing.assert_allclose(g, expect, rtol=1e-12, atol=1e-15)
    with np.errstate(over="ignore"), pytest.raises(FloatingPointError, match="non-finite returns under the controller from 8 of 9 rows"):
        # (y = 0 stays at 0, the others overflow)
        controller_returns(linear_model(a=1e200), layout, reward, lambda xi: 0.0 * xi[:, 0], y0[:, None], GAMMA, 5)


@pytest.mark.parametrize("gamma", [0.5, 0.9, 0.99, 0.999])
def test_the_return_horizon_leaves_one_percent_of_the_weight(gamma):
    n = return_horizon(gamma)
    assert gamma**n <= 0.01 < gamma ** (n - 1)
    assert return_horizon(1.0) == 100_000  # undiscounted: the cap
