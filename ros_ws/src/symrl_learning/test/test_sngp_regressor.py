"""SNGPRegressor: recovery, determinism, warm start, weights, exports."""

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

from symrl_learning.sngp import ARM_SET, HOPPER_SET, SNGPRegressor

SMALL = dict(population_size=100, n_generations=4000, epoch_length=1000, n_head=20, function_set=ARM_SET)


def known_problem(n=100, seed=0):
    X = np.random.default_rng(seed).uniform(-3, 3, size=(n, 3))
    return X, 2 * np.sin(X[:, 1]) - X[:, 1] * X[:, 2] + 0.5


def rmse(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


@pytest.fixture(scope="module")
def fitted():
    X, y = known_problem()
    return SNGPRegressor(random_state=0, **SMALL).fit(X, y), X, y


@pytest.mark.parametrize("seed", [0, 1])
def test_known_expression_is_recovered(seed):
    X, y = known_problem()
    m = SNGPRegressor(random_state=seed, **SMALL).fit(X, y)
    assert rmse(m.predict(X), y) < 1e-8
    X_new, y_new = known_problem(50, seed=99)  # unseen rows: the law itself was found
    assert rmse(m.predict(X_new), y_new) < 1e-8
    assert m.train_rmse_ < 1e-8


def test_fitted_attributes(fitted):
    m, X, _ = fitted
    assert isinstance(m.expression_, str) and m.expression_.startswith(repr(m.intercept_))
    assert len(m.features_) == len(m.coef_) and m.features_[:3] == ["x0", "x1", "x2"]  # linear terms
    assert len(m.features_) <= 3 + m.n_features
    assert m.complexity_ >= len(m.features_)
    assert m.n_features_in_ == 3 and m.variables_ == ["x0", "x1", "x2"]
    assert np.all(np.isfinite(m.coef_))
    assert m.n_generations_done_ > 0 and m.n_epochs_done_ == 4


def test_same_seed_same_model_other_seed_other_model():
    X, y = known_problem()
    params = dict(SMALL, n_generations=1000)
    a = SNGPRegressor(random_state=5, **params).fit(X, y)
    b = SNGPRegressor(random_state=5, **params).fit(X, y)
    c = SNGPRegressor(random_state=6, **params).fit(X, y)
    assert a.expression_ == b.expression_
    assert np.array_equal(a.predict(X), b.predict(X))
    assert a.expression_ != c.expression_


def structure(pop):
    return list(pop.fn), list(pop.a), list(pop.b), [list(c) if isinstance(c, list) else c for c in pop.cval]


def test_warm_fit_starts_from_the_old_population_and_its_cache():
    X, y = known_problem()
    m = SNGPRegressor(random_state=2, warm_start=True, **dict(SMALL, n_generations=1000))
    m.fit(X, y)
    pop = m._state.pop
    before, vals_before = structure(pop), list(pop.vals)
    y2 = np.cos(X[:, 0]) * X[:, 2]
    m.set_params(n_generations=0).fit(X, y2)
    # No generation: same population, same cached outputs (not recomputed), new target.
    assert m._state.pop is pop and structure(pop) == before
    assert all(a is b for a, b in zip(pop.vals, vals_before))
    start = m.train_rmse_
    gens = m.n_generations_done_
    m.set_params(n_generations=500).fit(X, y2)
    assert m.n_generations_done_ > gens and m.n_epochs_done_ == 2
    assert m.train_rmse_ <= start * (1 + 1e-9)  # the climb never loses ground
    assert rmse(m.predict(X), y2) == pytest.approx(m.train_rmse_, rel=1e-9, abs=1e-15)


def test_warm_start_continues_and_a_cold_fit_starts_over():
    X, y = known_problem()
    y2 = np.cos(X[:, 0]) * X[:, 2]
    params = dict(SMALL, n_generations=500)
    warm = SNGPRegressor(random_state=3, warm_start=True, **params).fit(X, y).fit(X, y2)
    cold = SNGPRegressor(random_state=3, **params).fit(X, y).fit(X, y2)
    fresh = SNGPRegressor(random_state=3, **params).fit(X, y2)
    assert warm.n_epochs_done_ == 2 and cold.n_epochs_done_ == 1
    assert cold.expression_ == fresh.expression_  # without warm_start a second fit forgets the first
    assert warm.get_params()["n_generations"] == 500  # fitting never changes a parameter


def test_warm_start_on_new_rows_keeps_the_structure():
    X, y = known_problem()
    m = SNGPRegressor(random_state=4, warm_start=True, **dict(SMALL, n_generations=500)).fit(X, y)
    before = structure(m._state.pop)
    X2, y2 = known_problem(80, seed=7)
    m.set_params(n_generations=0).fit(X2, y2)
    pop = m._state.pop
    assert pop.n == 80 and structure(pop) == before
    full = pop.full_outputs()  # the cache now holds the new rows' outputs
    assert all(np.array_equal(pop.vals[i], full[i]) for i in range(pop.layout.size) if not pop.dirty[i])
    assert rmse(m.predict(X2), y2) == pytest.approx(m.train_rmse_, rel=1e-9)
    m.set_params(n_generations=300).fit(X2, y2)
    assert m.n_epochs_done_ == 2


def test_sample_weights_ignore_zero_weight_rows():
    X, y = known_problem()
    y_bad = y.copy()
    y_bad[::5] += 10.0  # corrupted rows, weighted out
    w = np.ones(len(y))
    w[::5] = 0.0
    m = SNGPRegressor(random_state=0, **SMALL).fit(X, y_bad, sample_weight=w)
    keep = w > 0
    assert rmse(m.predict(X[keep]), y[keep]) < 1e-8
    with pytest.raises(ValueError):
        SNGPRegressor(**SMALL).fit(X, y, sample_weight=-w)


def test_no_inf_escapes_on_explosive_function_sets():
    rng = np.random.default_rng(1)
    X = rng.uniform(-50, 50, size=(120, 2))
    y = X[:, 0] ** 3 - 4 * X[:, 1]
    m = SNGPRegressor(random_state=1, population_size=80, n_generations=600, epoch_length=300, n_head=15,
                      max_depth=7, function_set=HOPPER_SET).fit(X, y)
    assert np.all(np.isfinite(m.coef_)) and np.isfinite(m.intercept_)
    extreme = np.array([[1e200, -1e200], [1e-300, 0.0], [-1e308, 1e308]])
    assert np.all(np.isfinite(m.predict(extreme)))


def test_input_checks(fitted):
    m, X, y = fitted
    with pytest.raises(ValueError):
        m.predict(X[:, :2])
    with pytest.raises(ValueError):
        SNGPRegressor(**SMALL).fit(np.array([[np.nan, 1.0, 2.0], [0.0, 1.0, 2.0]]), np.array([1.0, 2.0]))
    with pytest.raises(ValueError):
        SNGPRegressor(**SMALL).fit(X, y[:-1])
    with pytest.raises(NotFittedError):
        SNGPRegressor().predict(X)
    with pytest.raises(ValueError, match="y should be a 1d array"):
        SNGPRegressor(**SMALL).fit(X, np.column_stack([y, y]))


def test_params_follow_sklearn_conventions():
    m = SNGPRegressor(max_depth=5)
    p = m.get_params()
    assert p["max_depth"] == 5 and p["population_size"] == 500 and p["n_generations"] == 30000
    assert SNGPRegressor(**p).get_params() == p
    m.set_params(n_features=3)
    assert m.n_features == 3
    with pytest.raises(ValueError, match="Invalid parameter 'colour'"):
        m.set_params(colour="red")


def test_sympy_and_latex_agree_with_predict(fitted):
    import sympy

    m, X, _ = fitted
    expr = m.to_sympy()
    syms = sorted(expr.free_symbols, key=lambda s: s.name)
    f = sympy.lambdify(syms, expr, "numpy")
    cols = {f"x{i}": X[:, i] for i in range(3)}
    np.testing.assert_allclose(f(*(cols[s.name] for s in syms)), m.predict(X), rtol=1e-9, atol=1e-9)
    assert "x_{1}" in m.to_latex() or "x1" in m.to_latex()


def test_dict_round_trip_predicts_bit_for_bit(fitted):
    m, X, _ = fitted
    d = m.to_dict()
    back = SNGPRegressor.from_dict(d)
    assert back.expression_ == m.expression_ and back.features_ == m.features_
    assert np.array_equal(back.predict(X), m.predict(X))
    X_odd = np.random.default_rng(3).normal(size=(7, 3)) * 1e3
    assert np.array_equal(back.predict(X_odd), m.predict(X_odd))


def test_named_variables_reach_the_exports():
    X, y = known_problem()
    m = SNGPRegressor(random_state=0, variable_names=["alpha[k]", "alpha[k-1]", "u[k]"],
                      **dict(SMALL, n_generations=300)).fit(X, y)
    assert m.to_dict()["variables"] == ["alpha[k]", "alpha[k-1]", "u[k]"]
    assert {s.name for s in m.to_sympy().free_symbols} <= {"alpha_{k}", "alpha_{k-1}", "u_{k}"}


def test_early_stop_after_epochs_without_improvement():
    X, y = known_problem()
    m = SNGPRegressor(random_state=0, early_stop_epochs=2, **dict(SMALL, n_generations=20000, epoch_length=500))
    m.fit(X, y)
    assert rmse(m.predict(X), y) < 1e-8
    assert m.n_epochs_done_ < 40  # an exact fit cannot improve: the run stops early
    full = SNGPRegressor(random_state=0, **dict(SMALL, n_generations=2000, epoch_length=500)).fit(X, y)
    assert full.n_epochs_done_ == 4
