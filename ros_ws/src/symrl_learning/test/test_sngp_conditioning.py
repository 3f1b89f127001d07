"""The condition number of a model's regressors: what it measures, and that a fit reports it; with
``max_cancellation``, terms that cancel past it are regularised, so the model does not amplify an error in its
regressors some 1e4-fold."""

import numpy as np
import pytest

from symrl_learning.sngp import ARM_SET, SNGPRegressor
from symrl_learning.sngp.expression import Var
from symrl_learning.sngp.features import normalized_weights
from symrl_learning.sngp.model import SymbolicExpression
from symrl_learning.sngp.search import MAX_CANCELLATION, _least_squares, cancellation, weighted_rmse


def nearly_collinear(n=400, seed=0, apart=1e-4):
    """x0, a column ``apart`` (of its spread) away from x0, and a target that only the small difference explains:
    y = x0 + 1e-2 r = (1e-2 / apart) h - (1e-2 / apart - 1) x0 exactly (100 h - 99 x0 by default)."""
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(-1.0, 1.0, n)
    r = rng.standard_normal(n) * np.std(x0)
    h = x0 + apart * r
    return x0, h, x0 + 1e-2 * r


def test_a_cancelling_pair_of_regressors_shows_in_the_condition():
    x0, h, y = nearly_collinear()
    X = np.column_stack([x0, h])
    model = _least_squares([Var(0), Var(1)], 1, X, y, normalized_weights(len(y), None), ("x0", "h"))
    np.testing.assert_allclose(model.coef, [-99.0, 100.0], rtol=1e-6)  # 100x what their net effect needs
    assert model.condition(X) > 1e4
    assert SymbolicExpression((Var(0), Var(1)), (1.0, 1.0), 0.0, ("x0", "h")).condition(
        np.column_stack([x0, y - x0])) < 1.5  # the same information, uncorrelated columns


def test_a_fitted_model_reports_the_condition_of_its_regressors():
    rng = np.random.default_rng(3)
    X = rng.uniform(-2, 2, (150, 2))
    y = np.sin(X[:, 0]) + 0.5 * X[:, 1]
    m = SNGPRegressor(population_size=100, n_generations=2000, epoch_length=1000, n_head=20, function_set=ARM_SET,
                      random_state=0).fit(X, y)
    assert m.condition_ == pytest.approx(m.model_.condition(X)) and m.condition_ >= 1.0


def test_condition_ignores_offsets_and_sees_dependence():
    x = np.linspace(-1.0, 1.0, 50)
    X = np.column_stack([x, x**2 + 1e6])
    e = SymbolicExpression((Var(0), Var(1)), (1.0, 1.0), 0.0, ("a", "b"))
    assert e.condition(X) < 2.0  # x and x^2 are orthogonal on symmetric rows, whatever the offset
    assert e.condition(np.column_stack([x, 2 * x])) is None
    assert SymbolicExpression((Var(0),), (1.0,), 0.0, ("a",)).condition(x[:, None]) == 1.0


def test_terms_that_cancel_past_the_bound_are_regularised():
    x0, h, y = nearly_collinear(apart=1e-6)  # exact least squares: -9999 x0 + 10000 h, cancelling 2e4-fold
    X = np.column_stack([x0, h])
    w = normalized_weights(len(y), None)
    exact = np.linalg.lstsq(np.column_stack([np.ones(len(y)), x0, h]), y, rcond=None)[0]
    assert cancellation(exact[1:], [x0, h], w) > 1e4  # what the guard is for
    assert max(abs(c) for c in _least_squares([Var(0), Var(1)], 2, X, y, w, ("x0", "h")).coef) > 9e3  # unbounded
    model = _least_squares([Var(0), Var(1)], 2, X, y, w, ("x0", "h"), MAX_CANCELLATION)
    assert cancellation(model.coef, [x0, h], w) <= MAX_CANCELLATION * (1 + 1e-9)
    assert max(abs(c) for c in model.coef) < 1e3
    # It gives up only what needed the cancellation: the 1e-2 part, not the x0 part.
    assert weighted_rmse(model, X, y, w) < 1.01e-2 * np.std(x0)
    # The same through the estimator, both columns linear terms.
    m = SNGPRegressor(population_size=100, n_generations=200, epoch_length=100, max_cancellation=MAX_CANCELLATION,
                      random_state=0).fit(X, y)
    assert cancellation(m.model_.coef, m.model_.feature_matrix(X), w) <= MAX_CANCELLATION * (1 + 1e-9)


def test_terms_that_cancel_within_the_bound_keep_the_exact_least_squares():
    x0, h, y = nearly_collinear()  # -99 x0 + 100 h: about 200-fold, under the bound
    w = normalized_weights(len(y), None)
    model = _least_squares([Var(0), Var(1)], 2, np.column_stack([x0, h]), y, w, ("x0", "h"), MAX_CANCELLATION)
    np.testing.assert_allclose(model.coef, [-99.0, 100.0], rtol=1e-6)
