"""The decision rule and the closed loops of core/rollout.py, with and without an actuation delay."""

import numpy as np
import pytest

from symrl_learning.core.model import SymbolicModel
from symrl_learning.core.narx import NarxLayout
from symrl_learning.core.policy import Greedy, GreedyPolicy, decide
from symrl_learning.core.reward import QuadraticTracking
from symrl_learning.core.rollout import ModelPlant, PhysicalPlant, rewards_along, rollout
from symrl_learning.core.window import RegressorWindow
from symrl_learning.sngp import SymbolicExpression, parse

# y_{k+1} = A y_k + B u_k: unstable, so acting on a stale state costs.
A, B, R, GAMMA, P = 1.2, 0.5, 0.01, 0.95, 2.0
LAYOUT = NarxLayout(("y",), 1, 1)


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
    expr = SymbolicExpression((parse("x0"), parse("x1")), (A, B), 0.0, LAYOUT.columns)
    value = SymbolicExpression((parse("square(x0)"),), (-P,), 0.0, ("y[k]",))
    reward = QuadraticTracking("y", 0.0, input_weight=R).bind(LAYOUT)
    return GreedyPolicy(LAYOUT, SymbolicModel(LAYOUT, {"y": expr}), value, np.linspace(-2, 2, 41), reward, GAMMA,
                        delay)


def physical(pol, x0, n, plant_delay=0):
    run = rollout(PhysicalPlant(LinearPlant()), Greedy(pol), [x0], n, plant_delay=plant_delay)
    return run.y[0], run.u[0]


def test_the_window_fills_once_the_delayed_decisions_are_known():
    pol = policy(delay=2)
    w = RegressorWindow.for_policy(pol)
    safe = []
    for k in range(4):
        w.push(k, [0.5], 0.0)
        safe.append(bool(decide(pol, w, safe_input=0.25).safe[0]))
        if k == 1:  # what is on the way after the warm-up: the two safe inputs
            np.testing.assert_array_equal(w.pending_inputs(), [[0.25, 0.25]])
    # Steps 0 and 1 send the safe input: until then nothing known is on the way.
    assert safe == [True, True, False, False]
    w.push(7, [0.5], 0.0)  # a gap: what was on the way is no longer known
    assert not w.full and w.breaks == 1


def test_a_delayed_plant_under_the_compensating_policy_follows_the_undelayed_loop_late():
    x0, n = [1.0], 30
    y_free, _ = physical(policy(0), x0, n)
    y_late, u_late = physical(policy(1), x0, n, plant_delay=1)
    # Step 0 sends the safe 0, applied over step 1; the decision at 1 sees the
    # predicted y_2 exactly, so from y_2 on it is the undelayed loop started there.
    assert u_late[0] == 0.0 and u_late[1] == 0.0
    y_again, _ = physical(policy(0), y_late[2], n - 2)
    np.testing.assert_allclose(y_late[2:], y_again, rtol=0, atol=1e-12)
    # Both settle (to the +-0.03 limit cycle the 0.1-spaced actions leave).
    assert abs(y_late[-1, 0]) < 0.05 and abs(y_free[-1, 0]) < 0.05
    # Without the compensation the same delayed plant is driven worse.
    y_blind, _ = physical(policy(0), x0, n, plant_delay=1)
    assert float(np.sum(y_late[:, 0] ** 2)) < float(np.sum(y_blind[:, 0] ** 2))


def test_many_starts_at_once_give_each_start_its_own_run_exactly():
    starts = [[1.0], [-0.7], [0.3]]
    together = rollout(PhysicalPlant(LinearPlant()), Greedy(policy(0)), starts, 20)
    for i, x0 in enumerate(starts):
        alone = rollout(PhysicalPlant(LinearPlant()), Greedy(policy(0)), [x0], 20)
        np.testing.assert_array_equal(together.y[i], alone.y[0])
        np.testing.assert_array_equal(together.u[i], alone.u[0])


def model_run(pol, starts, n):
    run = rollout(ModelPlant(LAYOUT, pol.model), Greedy(pol), starts, n, plant_delay=pol.input_delay, start_at_rest=True)
    return run.y, run.u, rewards_along(pol.reward, LAYOUT, run.y, run.u)


def test_model_simulation_of_the_delayed_loop_is_the_undelayed_one_a_step_late():
    # At rest the input on the way is 0: y_1 = A y_0, then the decisions taken at
    # the predicted regressor make the undelayed closed loop from y_1.
    starts = np.array([[1.0], [-0.5]])
    ys, us, rs = model_run(policy(1), starts, 25)
    ys0, us0, rs0 = model_run(policy(0), A * starts, 24)
    assert np.all(us[:, 0] == 0.0)
    np.testing.assert_allclose(ys[:, 1:], ys0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(us[:, 1:], us0)
    np.testing.assert_allclose(rs[:, 1:], rs0, rtol=0, atol=1e-12)


def test_rewards_along_a_run_use_the_rest_before_the_start():
    lay = NarxLayout(("y",), 2, 2)
    reward = QuadraticTracking("y", 1.0, input_weight=0.5).bind(lay)
    y = np.array([[[0.0], [0.5], [2.0]]])
    u = np.array([[1.0, -2.0]])
    r = rewards_along(reward, lay, y, u)
    np.testing.assert_array_equal(r, [[-(1.0 + 0.5), -(0.25 + 0.5 * 4.0)]])


def test_a_negative_or_fractional_delay_is_refused():
    with pytest.raises(ValueError, match="input_delay"):
        policy(-1)
    with pytest.raises(ValueError, match="input_delay"):
        policy(0.5)
