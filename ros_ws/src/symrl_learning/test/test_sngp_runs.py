"""Multi-run fitting: derived seeds, validation-best selection, independence of n_jobs."""

import numpy as np
import pytest

from symrl_learning.sngp import ARM_SET, fit_runs, rmse, run_seeds, select_best

PARAMS = dict(population_size=60, n_generations=400, epoch_length=200, n_head=10, function_set=ARM_SET)


def data():
    rng = np.random.default_rng(11)
    X = rng.uniform(-2, 2, size=(90, 2))
    y = np.sin(X[:, 0]) * X[:, 1] + np.cos(2 * X[:, 1]) + 0.01 * rng.normal(size=90)
    return X[:60], y[:60], X[60:], y[60:]


@pytest.fixture(scope="module")
def runs():
    Xt, yt, Xv, yv = data()
    seen = []
    res = fit_runs(Xt, yt, Xv, yv, n_runs=4, seed=42, n_jobs=1, progress=seen.append, **PARAMS)
    return res, seen


def test_selection_picks_the_validation_best(runs):
    res, _ = runs
    _, _, Xv, yv = data()
    recomputed = [rmse(m.predict(Xv), yv) for m in res.models]
    assert np.array_equal(res.val_rmse, recomputed)
    assert res.best_index == int(np.argmin(recomputed))
    assert res.best is res.models[res.best_index]
    assert res.best_val_rmse == min(recomputed)
    assert res.median_val_rmse == pytest.approx(float(np.median(recomputed)))
    assert len(set(recomputed)) > 1  # the runs really differ
    assert res.run_rmses == [float(v) for v in recomputed]


def test_progress_is_reported_per_run(runs):
    _, seen = runs
    assert [p["done"] for p in seen] == [1, 2, 3, 4]
    assert all(p["total"] == 4 for p in seen)
    assert seen[-1]["eta_s"] == 0
    assert np.isfinite(seen[-1]["best_val_rmse"])


def test_same_models_whatever_the_number_of_workers(runs):
    res1, _ = runs
    Xt, yt, Xv, yv = data()
    res2 = fit_runs(Xt, yt, Xv, yv, n_runs=4, seed=42, n_jobs=2, **PARAMS)
    assert res2.n_jobs == 2 and res2.seeds == res1.seeds == run_seeds(42, 4)
    assert [m.expression_ for m in res2.models] == [m.expression_ for m in res1.models]
    assert np.array_equal(res2.val_rmse, res1.val_rmse)
    assert res2.best_index == res1.best_index


def test_select_best_treats_non_finite_as_worst():
    assert select_best([np.nan, 3.0, 1.0, 1.0, np.inf]) == 2


def test_bad_parameters_fail_before_any_run():
    Xt, yt, Xv, yv = data()
    with pytest.raises(ValueError):
        fit_runs(Xt, yt, Xv, yv, n_runs=2, colour="red")
