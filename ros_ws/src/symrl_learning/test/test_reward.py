"""Rewards as data: the paper's eq. (15), weighted terms on errors, differences and the input, wrapped angles."""

import numpy as np
import pytest

from symrl_learning.core.narx import NarxLayout
from symrl_learning.core.reward import QuadraticTracking, RewardError, parse_reward, wrap

LAYOUT = NarxLayout(("alpha", "beta"), 2, 2)  # xi = [a_k, a_k-1, b_k, b_k-1, u_k-1]


def rows(n=50, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 5)) * 4, rng.normal(size=n) * 3, rng.normal(size=(n, 2)) * 4


def test_the_paper_form_is_eq_15_bit_for_bit():
    xi, u, y_next = rows()
    r = QuadraticTracking("alpha", 0.785, weight=2.0, input_weight=0.1).bind(LAYOUT)(xi, u, y_next)
    by_hand = -2.0 * (0.785 - xi[:, 0]) ** 2 - 0.1 * u**2  # the formula of eq. (15) with an input term
    np.testing.assert_array_equal(r, by_hand)
    nxt = QuadraticTracking("beta", 1.0, on="next").bind(LAYOUT)(xi, u, y_next)
    np.testing.assert_array_equal(nxt, -(1.0 - y_next[:, 1]) ** 2)


def test_terms_on_errors_differences_and_the_input():
    xi, u, y_next = rows()
    doc = {"type": "quadratic", "terms": [
        {"output": "alpha", "reference": 0.5, "weight": 1.0},
        {"output": "beta", "reference": -1.0, "weight": 0.5},
        {"output": "alpha", "difference": True, "weight": 0.2},
        {"input": True, "weight": 0.01}]}
    r = parse_reward(doc).bind(LAYOUT)(xi, u, y_next)
    expect = -((xi[:, 0] - 0.5) ** 2 + 0.5 * (xi[:, 2] + 1.0) ** 2 + 0.2 * (xi[:, 0] - xi[:, 1]) ** 2 + 0.01 * u**2)
    np.testing.assert_allclose(r, expect, rtol=1e-15, atol=0)
    nxt = parse_reward({**doc, "on": "next"}).bind(LAYOUT)(xi, u, y_next)
    expect = -((y_next[:, 0] - 0.5) ** 2 + 0.5 * (y_next[:, 1] + 1.0) ** 2 + 0.2 * (y_next[:, 0] - xi[:, 0]) ** 2
               + 0.01 * u**2)
    np.testing.assert_allclose(nxt, expect, rtol=1e-15, atol=0)
    assert parse_reward(parse_reward(doc).to_dict()) == parse_reward(doc)  # the file form round-trips


def test_an_angle_is_measured_wrapped():
    reward = parse_reward({"type": "quadratic", "angles": ["alpha"],
                           "terms": [{"output": "alpha", "reference": np.pi}]}).bind(LAYOUT)
    up = np.array([np.pi, 3 * np.pi, -np.pi, np.pi + 0.1, -np.pi - 0.1])
    xi = np.column_stack([up, up, np.zeros((5, 3))])
    np.testing.assert_allclose(reward(xi, np.zeros(5), np.zeros((5, 2))), [0, 0, 0, -0.01, -0.01], atol=1e-12)
    assert wrap(np.pi) == np.pi and abs(wrap(-np.pi) - np.pi) < 1e-15 and abs(wrap(7.0) - (7.0 - 2 * np.pi)) < 1e-15
    assert reward.spec.error(np.array([3 * np.pi + 0.05]))[0] == pytest.approx(0.05)


@pytest.mark.parametrize("doc,why", [
    ({"type": "linear"}, "is not one of"),
    ({"type": "quadratic", "terms": []}, "non-empty list"),
    ({"type": "quadratic", "terms": [{"input": True}]}, "at least one error term"),
    ({"type": "quadratic", "terms": [{"output": "alpha"}]}, "needs 'reference'"),
    ({"type": "quadratic", "terms": [{"output": "alpha", "reference": 1, "weight": -1}]}, "must be >= 0"),
    ({"type": "quadratic", "terms": [{"output": "alpha", "reference": "up"}]}, "reference: must be a number"),
    ({"type": "quadratic", "terms": [{"output": "alpha", "reference": 1, "gain": 2}]}, "unknown field(s) ['gain']"),
    ({"type": "quadratic", "terms": [{"output": "alpha", "difference": True, "reference": 1}]}, "no reference"),
    ({"type": "quadratic", "on": "later", "terms": [{"output": "alpha", "reference": 1}]}, "'current' or 'next'"),
    ({"type": "quadratic_tracking", "output": "alpha"}, "missing field 'reference'"),
    ({"type": "quadratic_tracking", "output": "alpha", "reference": float("inf")}, "must be finite"),
])
def test_malformed_rewards_are_refused(doc, why):
    with pytest.raises(RewardError) as err:
        parse_reward(doc, "cfg.reward")
    assert why in str(err.value)


def test_binding_checks_the_layout():
    with pytest.raises(RewardError, match="'gamma' is not an output"):
        QuadraticTracking("gamma", 0.0).bind(LAYOUT)
    diff = parse_reward({"type": "quadratic", "terms": [{"output": "y", "reference": 0}, {"output": "y", "difference": True}]})
    with pytest.raises(RewardError, match="needs y\\[k-1\\]"):
        diff.bind(NarxLayout(("y",), 1, 1))
    parse_reward({**diff.to_dict(), "on": "next"}).bind(NarxLayout(("y",), 1, 1))  # y_{k+1} - y_k is there


PILCO = "exp(-8.0 * (square(alpha[k] + 0.6 * sin(beta[k])) + square(0.6 + 0.6 * cos(beta[k])))) - 1"


def expression_doc(text=PILCO, **extra):
    return {"type": "expression", "expression": text, "target": {"output": "beta", "reference": np.pi}, **extra}


def test_an_expression_reward_is_its_formula_on_the_regressor_the_input_and_the_next_outputs():
    xi, u, y_next = rows()
    r = parse_reward(expression_doc()).bind(LAYOUT)(xi, u, y_next)
    d2 = (xi[:, 0] + 0.6 * np.sin(xi[:, 2])) ** 2 + (0.6 + 0.6 * np.cos(xi[:, 2])) ** 2  # the pole tip's distance
    np.testing.assert_allclose(r, np.exp(-d2 / (2 * 0.25**2)) - 1, rtol=1e-12, atol=1e-15)
    text = "-1.0 * square(beta[k+1] - 3.0) - 0.01 * u[k] * u[k] - 0.5 * square(alpha[k] - alpha[k-1])"
    r = parse_reward(expression_doc(text)).bind(LAYOUT)(xi, u, y_next)
    np.testing.assert_allclose(r, -(y_next[:, 1] - 3.0) ** 2 - 0.01 * u**2 - 0.5 * (xi[:, 0] - xi[:, 1]) ** 2,
                               rtol=1e-12)


def test_an_expression_reward_round_trips_and_is_judged_by_its_target():
    spec = parse_reward(expression_doc()).with_angles(["beta"])
    again = parse_reward(spec.to_dict())
    assert again == spec and again.output == "beta" and again.reference == np.pi
    assert again.error(np.array([np.pi + 0.1, 3 * np.pi])) == pytest.approx([0.1, 0.0])  # wrapped: an angle
    assert parse_reward(expression_doc()).bind(LAYOUT).output_index == 1


@pytest.mark.parametrize("doc,message", [
    (expression_doc("exp(gamma[k])"), "expression: 'exp(gamma[k])'"),
    (expression_doc("__import__('os').system('true')"), "expression"),
    (expression_doc("alpha[k] ** 2"), "expression"),
    ({"type": "expression", "expression": "alpha[k]"}, "target: must be {output: NAME, reference: NUMBER}"),
    (expression_doc(target={"output": "gamma", "reference": 0.0}), "target.output: 'gamma'"),
    (expression_doc(on="next"), "unknown field(s) ['on']"),
    (expression_doc(""), "expression: must be a text"),
])
def test_a_bad_expression_reward_is_refused_naming_the_field(doc, message):
    with pytest.raises(RewardError) as err:
        parse_reward(doc).bind(LAYOUT)
    assert message in str(err.value)
