"""V sees an angle through its period: the same value at alpha and alpha + 2 pi, in the pure maths and in a
policy file read back; without angles it sees the regressors as they are (the paper's configs)."""

import math

import numpy as np
import pytest

from symrl_learning.core.model import SymbolicModel
from symrl_learning.core.narx import NarxLayout
from symrl_learning.core.reward import QuadraticReward, QuadraticTracking, Term
from symrl_learning.core.value_inputs import ValueInputs
from symrl_learning.io.jsonfile import ArtifactError
from symrl_learning.io.policy_file import load_policy, policy_to_dict, save_policy
from symrl_learning.sngp import SymbolicExpression, parse

LAYOUT = NarxLayout(("alpha",), 2, 2)  # xi = [alpha[k], alpha[k-1], u[k-1]]


def expr(features, coef, intercept, variables):
    return SymbolicExpression(tuple(parse(f) for f in features), tuple(coef), intercept, tuple(variables))


def test_inputs_of_an_angle_are_periodic_and_keep_the_velocity():
    inputs = ValueInputs(LAYOUT, ("alpha",))
    assert inputs.names == ("sin(alpha[k])", "cos(alpha[k])", "alpha[k]-alpha[k-1]", "u[k-1]")
    xi = np.array([[0.3, 0.2, 1.0], [3.0, 2.9, -2.0]])
    turned = xi + np.array([2 * math.pi, 2 * math.pi, 0.0])
    np.testing.assert_allclose(inputs(turned), inputs(xi), atol=1e-12)
    np.testing.assert_allclose(inputs(xi)[:, 2], [0.1, 0.1], atol=1e-12)
    # An angle reported in (-pi, pi]: the step across the cut is the small one, not 2 pi.
    cut = np.array([[-math.pi + 0.05, math.pi - 0.05, 0.0]])
    assert inputs(cut)[0, 2] == pytest.approx(0.1)


def test_without_angles_v_sees_the_regressors():
    inputs = ValueInputs(LAYOUT)
    xi = np.array([[0.3, 0.2, 1.0]])
    assert inputs.names == LAYOUT.regressors and inputs(xi) is not None
    np.testing.assert_array_equal(inputs(xi), xi)
    with pytest.raises(ValueError, match="beta"):
        ValueInputs(LAYOUT, ("beta",))


def upright_policy(tmp_path, periodic: bool):
    """The known arm-like model, V = -(1 + cos alpha) (0 at the upright, -2 hanging down) over periodic inputs,
    or V = -(alpha - pi)^2 over the raw regressors."""
    f = expr(["x0", "x1", "x2", "x3"], [1.9, -0.9, 0.02, 0.03], 0.0, LAYOUT.columns)
    model = SymbolicModel(LAYOUT, {"alpha": f}, {"alpha": {"val_rmse": 0.0}})
    reward = QuadraticReward((Term("error", 1.0, "alpha", math.pi),), "current", ("alpha",))
    names = ValueInputs(LAYOUT, ("alpha",) if periodic else ()).names
    v = (expr(["x1"], [-1.0], -1.0, names) if periodic
         else expr(["square(x0)", "x0"], [-1.0, 2 * math.pi], -math.pi**2, names))
    doc = policy_to_dict("arm", 0.05, model, v, range(-3, 4), 0.99, reward, {"cumulative_reward": 0.0}, {})
    save_policy(tmp_path / "policy.json", doc)
    return load_policy(tmp_path / "policy.json")


def test_a_policy_file_with_periodic_v_acts_the_same_a_turn_apart(tmp_path):
    loaded = upright_policy(tmp_path, periodic=True)
    assert loaded.value.inputs.periodic
    for a in (0.4, 2.0, 3.0, 4.5):
        xi = np.array([a, a - 0.05, 0.0])
        turned = xi + np.array([2 * math.pi, 2 * math.pi, 0.0])
        assert loaded.value.predict(turned)[0] == pytest.approx(loaded.value.predict(xi)[0])
        assert loaded.action(turned) == loaded.action(xi)
    # The raw form of the same file format still loads and is read as raw.
    raw = upright_policy(tmp_path, periodic=False)
    assert not raw.value.inputs.periodic
    xi = np.array([[3.0, 3.0, 0.0]])
    assert raw.value.predict(xi + [2 * math.pi, 2 * math.pi, 0])[0] != pytest.approx(raw.value.predict(xi)[0])


def test_a_v_over_inputs_the_reward_does_not_declare_is_refused(tmp_path):
    f = expr(["x0"], [1.0], 0.0, LAYOUT.columns)
    model = SymbolicModel(LAYOUT, {"alpha": f}, {"alpha": {"val_rmse": 0.0}})
    v = expr(["x1"], [-1.0], 0.0, ValueInputs(LAYOUT, ("alpha",)).names)
    plain = QuadraticTracking("alpha", math.pi)  # no angles: V must be over the regressors
    with pytest.raises(ValueError, match="not V's inputs"):
        policy_to_dict("arm", 0.05, model, v, range(-3, 4), 0.99, plain, {}, {})
    periodic = QuadraticReward((Term("error", 1.0, "alpha", math.pi),), "current", ("alpha",))
    doc = policy_to_dict("arm", 0.05, model, v, range(-3, 4), 0.99, periodic, {}, {})
    doc["value"]["variables"] = ["a", "b", "c", "d"]
    save_policy(tmp_path / "p.json", doc)
    with pytest.raises(ArtifactError, match=r"value\.variables.*sin\(alpha\[k\]\)"):
        load_policy(tmp_path / "p.json")
