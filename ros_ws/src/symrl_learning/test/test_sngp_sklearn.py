"""SNGPRegressor as a scikit-learn estimator: check_estimator, clone, Pipeline, CV, grid search."""

import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.model_selection import GridSearchCV, KFold, cross_val_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.estimator_checks import check_estimator

from symrl_learning.sngp import SNGPRegressor

# A budget of milliseconds per fit: check_estimator fits a few hundred times.
TINY = dict(population_size=60, n_generations=20, epoch_length=10, n_head=8, n_constants=4, n_transformed=4,
            n_features=3, ltv_iterations=5, function_set=("*", "+", "-"))

# The one check that cannot apply to this search, and why. (check_array_api_input is
# skipped by scikit-learn itself: it needs SCIPY_ARRAY_API; SNGP computes in numpy only.)
EXPECTED_FAILURES = {
    "check_sample_weight_equivalence_on_dense_data": (
        "weights of 2 and a row given twice are equal in exact arithmetic, not in floating point: SNGP accepts "
        "a mutation when the weighted training error does not grow, so the last bits of that error steer the "
        "search and the two fits end at different expressions"),
}


def test_check_estimator_passes_every_check_that_applies():
    failed = {}

    def record(estimator, check_name, exception, status, expected_to_fail, expected_to_fail_reason):
        if status == "failed":
            failed[check_name] = repr(exception)[:300]

    check_estimator(SNGPRegressor(random_state=0, **TINY), expected_failed_checks=EXPECTED_FAILURES,
                    on_fail=None, callback=record)
    assert failed == {}, "\n".join(f"{k}: {v}" for k, v in failed.items())


def data(n=120, seed=0):
    X = np.random.default_rng(seed).uniform(-2, 2, size=(n, 3))
    return X, 1.5 * X[:, 0] - X[:, 1] * X[:, 2] + 0.3


def test_clone_pipeline_cross_validation_and_grid_search():
    X, y = data()
    est = SNGPRegressor(random_state=1, **dict(TINY, n_generations=200, epoch_length=100))
    copy = clone(est)
    assert copy.get_params() == est.get_params() and not hasattr(copy, "model_")
    with pytest.raises(NotFittedError):
        copy.predict(X)
    pipe = make_pipeline(StandardScaler(), est).fit(X, y)
    assert pipe.score(X, y) > 0.9
    scores = cross_val_score(est, X, y, cv=KFold(3, shuffle=True, random_state=0), scoring="r2")
    assert len(scores) == 3 and np.all(scores > 0.5)
    grid = GridSearchCV(est, {"n_features": [1, 3], "max_depth": [2, 4]}, cv=3).fit(X, y)
    assert set(grid.best_params_) == {"n_features", "max_depth"}
    assert grid.best_estimator_.n_features_in_ == 3 and grid.best_score_ > 0.5
    assert "n_generations=200" in repr(est) and repr(est).startswith("SNGPRegressor(")


def test_dataframe_column_names_become_the_expression_variables():
    X, y = data()
    frame = pd.DataFrame(X, columns=["alpha", "beta", "u"])
    m = SNGPRegressor(random_state=0, **dict(TINY, n_generations=200, epoch_length=100)).fit(frame, y)
    assert list(m.feature_names_in_) == ["alpha", "beta", "u"]
    assert m.variables_ == ["alpha", "beta", "u"] and m.to_dict()["variables"] == ["alpha", "beta", "u"]
    with pytest.warns(UserWarning, match="does not have valid feature names"):
        np.testing.assert_array_equal(m.predict(frame), m.predict(frame.to_numpy()))
    with pytest.raises(ValueError, match="feature names should match"):
        m.predict(frame.rename(columns={"u": "v"}))
