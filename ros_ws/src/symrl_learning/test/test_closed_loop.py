"""The decision rule and the pure closed-loop engine, with and without an actuation delay."""

import numpy as np
import pytest

from symrl_learning.artifacts import ModelLayout, SymbolicModel
from symrl_learning.closed_loop import decide, run_physical
from symrl_learning.greedy import GreedyPolicy, simulate_on_model
from symrl_learning.narx import NarxLayout
from symrl_learning.reward import QuadraticTracking
from symrl_learning.sngp import SNGPRegressor, SymbolicExpression, parse
from symrl_learning.window import RegressorWindow

# y_{k+1} = A y_k + B u_k: unstable, so acting on a stale state costs.
A, B, R, GAMMA, P = 1.2, 0.5, 0.01, 0.95, 2.0


class LinearPlant:
    """The plant the model describes exactly (the physical model of this test)."""

    name, ts = "linear", 0.1

    def check_state(self, x):
        return np.asarray(x, dtype=float)

    def output(self, x):
        return x.copy()

    def saturate(self, u):
        return float(np.clip(u, -2.0, 2.0))

    def step(self, x, u):
        return A * x + B * u


def policy(delay=0):
    layout = ModelLayout.narx(("y",), 1, 1)
    expr = SymbolicExpression((parse("x0"), parse("x1")), (A, B), 0.0, tuple(layout.columns))
    model = SymbolicModel(layout, {"y": SNGPRegressor.from_dict(expr.to_dict())})
    value = SymbolicExpression((parse("square(x0)"),), (-P,), 0.0, ("y[k]",))
    lay = NarxLayout(("y",), 1, 1)
    reward = QuadraticTracking("y", 0.0, input_weight=R).bind(lay)
    return GreedyPolicy(lay, model, SNGPRegressor.from_dict(value.to_dict()), np.linspace(-2, 2, 41), reward,
                        GAMMA, delay)


def test_the_window_fills_once_the_delayed_decisions_are_known():
    pol = policy(delay=2)
    w = RegressorWindow.for_policy(pol)
    safe = []
    for k in range(4):
        w.push(k, [0.5], 0.0)
        safe.append(decide(pol, w, safe_u=0.25).safe)
    # Steps 0 and 1 send the safe input: until then nothing known is on the way.
    assert safe == [True, True, False, False]
    assert len(w.pending_inputs()) == 2
    w.push(7, [0.5], 0.0)  # a gap: what was on the way is no longer known
    assert not w.full and len(w.pending_inputs()) == 0


def test_a_delayed_plant_under_the_compensating_policy_follows_the_undelayed_loop_late():
    plant, x0, n = LinearPlant(), [1.0], 30
    free = run_physical(plant, policy(0), x0, n)
    late = run_physical(plant, policy(1), x0, n, plant_delay=1)
    # Step 0 sends the safe 0, applied over step 1; the decision at 1 sees the
    # predicted y_2 exactly, so from y_2 on it is the undelayed loop started there.
    assert late.u[0] == 0.0 and late.u[1] == 0.0
    again = run_physical(plant, policy(0), late.y[2], n - 2)
    np.testing.assert_allclose(late.y[2:], again.y, rtol=0, atol=1e-12)
    # Both settle (to the +-0.03 limit cycle the 0.1-spaced actions leave).
    assert abs(late.y[-1, 0]) < 0.05 and abs(free.y[-1, 0]) < 0.05
    # Without the compensation the same delayed plant is driven worse.
    blind = run_physical(plant, policy(0), x0, n, plant_delay=1)
    cost = [float(np.sum(r.y[:, 0] ** 2)) for r in (late, blind)]
    assert cost[0] < cost[1]


def test_model_simulation_of_the_delayed_loop_is_the_undelayed_one_a_step_late():
    # At rest the input on the way is 0: y_1 = A y_0, then the decisions taken at
    # the predicted regressor make the undelayed closed loop from y_1.
    starts = np.array([[1.0], [-0.5]])
    ys, us, rs = simulate_on_model(policy(1), starts, 25)
    ys0, us0, rs0 = simulate_on_model(policy(0), A * starts, 24)
    assert np.all(us[:, 0] == 0.0)
    np.testing.assert_allclose(ys[:, 1:], ys0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(us[:, 1:], us0)
    np.testing.assert_allclose(rs[:, 1:], rs0, rtol=0, atol=1e-12)


def test_a_negative_or_fractional_delay_is_refused():
    with pytest.raises(ValueError, match="input_delay"):
        policy(-1)
    with pytest.raises(ValueError, match="input_delay"):
        policy(0.5)
