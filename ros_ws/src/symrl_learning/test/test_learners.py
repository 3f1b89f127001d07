"""The model learners beside SNGP (least squares, SINDy), the free-run error, and ``learn --compare``."""

import json

import numpy as np
import pytest

from symrl_learning.cli.learn import main as learn_main
from symrl_learning.core.model import SymbolicModel, multistep_rmse
from symrl_learning.core.narx import Episode, NarxLayout, build_dataset
from symrl_learning.io.model_file import load_model, save_model
from symrl_learning.io.policy_file import load_policy
from symrl_learning.io.yamlfile import load_yaml_text
from symrl_learning.learners import Fold, fit_basis_model
from symrl_learning.learners.basis import library
from symrl_learning.sngp import parse, to_text

NAMES = ("a[k]", "a[k-1]", "u[k-1]", "u[k]")


def truth(X):
    return 1.0 + 1.9 * X[:, 0] - 0.9 * X[:, 1] + 0.05 * X[:, 2] * X[:, 3] - 0.02 * np.sin(X[:, 0])


@pytest.fixture(scope="module")
def rows():
    X = np.random.default_rng(0).normal(size=(900, 4))
    return X[:600], truth(X[:600]), X[600:], truth(X[600:])


def test_the_library_is_monomials_then_the_function_sets_unary_functions():
    texts = [to_text(f) for f in library(2, 2, ("mul", "add", "sin", "square", "sign"))]
    # square is a monomial already; binary functions are what the monomials are built of
    assert texts == ["x0", "x1", "(x0 * x0)", "(x0 * x1)", "(x1 * x1)", "sin(x0)", "sin(x1)", "sign(x0)", "sign(x1)"]
    with pytest.raises(ValueError, match="model.degree"):
        library(2, 0)


@pytest.mark.parametrize("method", ["least_squares", "sindy"])
def test_a_model_in_the_library_is_found_exactly(rows, method):
    Xt, yt, Xv, yv = rows
    fit = fit_basis_model(method, Fold(Xt, yt), Fold(Xv, yv), NAMES, ("sin", "cos"), 2)
    expr = fit.expr
    assert fit.val_rmse < 1e-12 and fit.train_rmse < 1e-12 and fit.seconds < 30
    if method == "sindy":  # sparse: exactly the true terms are left
        assert sorted(to_text(f) for f in expr.features) == sorted(["x0", "x1", "(x2 * x3)", "sin(x0)"])
        np.testing.assert_allclose(sorted(expr.coef), sorted([1.9, -0.9, 0.05, -0.02]), rtol=1e-9)


def test_an_extra_term_in_the_columns_names_is_fitted_with_the_library(rows):
    Xt, yt, Xv, yv = rows
    friction = np.sign(Xt[:, 0] - Xt[:, 1])  # no column alone holds it
    train, val = Fold(Xt, yt + 0.3 * friction), Fold(Xv, yv + 0.3 * np.sign(Xv[:, 0] - Xv[:, 1]))
    assert fit_basis_model("least_squares", train, val, NAMES, ("sin",), 2).val_rmse > 1e-2
    fit = fit_basis_model("least_squares", train, val, NAMES, ("sin",), 2, extra=["sign(a[k] - a[k-1])"])
    expr = fit.expr
    assert fit.val_rmse < 1e-12 and to_text(expr.features[-1]) == "sign((x0 - x1))"
    assert expr.coef[-1] == pytest.approx(0.3)
    with pytest.raises(ValueError, match=r"'sign\(b\[k\]\)'.*the variables are"):
        fit_basis_model("least_squares", Fold(Xt, yt), Fold(Xv, yv), NAMES, (), 1, extra=["sign(b[k])"])


def test_a_library_model_round_trips_through_model_json(rows, tmp_path):
    Xt, yt, Xv, yv = rows
    expr = fit_basis_model("least_squares", Fold(Xt, yt), Fold(Xv, yv), NAMES, ("sin",), 3).expr
    layout = NarxLayout(("a",), 2, 2)
    save_model(tmp_path / "model.json", SymbolicModel(layout, {"a": expr}, {"a": {"val_rmse": 1.0}}))
    back = load_model(tmp_path / "model.json")
    np.testing.assert_array_equal(back.predict(Xv)[:, 0], expr.predict(Xv))  # bit for bit


def test_an_outlier_row_can_be_weighted_out(rows):
    Xt, yt, Xv, yv = rows
    y_bad = yt.copy()
    y_bad[7] += 50.0
    w = np.ones(len(yt))
    w[7] = 0.0
    val_weighted = fit_basis_model("least_squares", Fold(Xt, y_bad, w), Fold(Xv, yv), NAMES, ("sin",), 2).val_rmse
    val_plain = fit_basis_model("least_squares", Fold(Xt, y_bad), Fold(Xv, yv), NAMES, ("sin",), 2).val_rmse
    assert val_weighted < 1e-10 < val_plain


def episodes_of(f, n_eps=3, n=120, seed=1):
    rng = np.random.default_rng(seed)
    out = []
    for e in range(n_eps):
        u = rng.uniform(-1, 1, n - 1)
        y = [0.1 * e, 0.1 * e]
        for k in range(1, n - 1):
            y.append(f(y[k], y[k - 1], u[k - 1], u[k]))
        out.append(Episode(np.array(y)[:, None], u, f"episode {e}", 0))
    return out


def test_free_run_error_is_zero_for_the_true_model_and_grows_with_the_horizon_for_a_wrong_one():
    layout = NarxLayout(("a",), 2, 2)

    def f(a, a1, u1, u):
        return 1.5 * a - 0.6 * a1 + 0.1 * u

    data = build_dataset(episodes_of(f), layout)
    exact = SymbolicModel(layout, {"a": _linear([1.5, -0.6, 0.0, 0.1])})
    wrong = SymbolicModel(layout, {"a": _linear([1.5, -0.6, 0.0, 0.11])})
    starts = np.arange(0, len(data), 7)
    short, long = multistep_rmse(wrong, data, starts, 5), multistep_rmse(wrong, data, starts, 50)
    assert multistep_rmse(exact, data, starts, 50)["rmse"]["a"] < 1e-12
    assert 0 < short["rmse"]["a"] < long["rmse"]["a"]
    # Only windows inside one episode count: 3 episodes of 118 rows, 50 steps each.
    per_episode = [np.sum((data.episode[starts] == e) & (data.k[starts] <= data.k[data.episode == e].max() - 49))
                   for e in range(3)]
    assert long["windows"] == sum(per_episode) < len(starts)
    unstable = SymbolicModel(layout, {"a": _linear([3.0, 0.0, 0.0, 0.0])})  # one step off, then 3^k
    blown = multistep_rmse(unstable, data, starts, 50)
    assert blown["rmse"]["a"] > 1e15 and blown["diverged"] == 0  # clipped arithmetic stays finite


def _linear(coef):
    from symrl_learning.sngp.model import SymbolicExpression

    return SymbolicExpression(tuple(parse(f"x{i}", 4) for i in range(4)), tuple(coef), 0.0, NAMES)


@pytest.mark.slow
def test_compare_runs_every_learner_to_a_policy_on_the_same_split(simulated_bag, tmp_path, capsys):
    from pathlib import Path

    import yaml

    config = Path(__file__).resolve().parents[1] / "config"
    bag = tmp_path / "bag"
    simulated_bag(bag, "arm", config / "protocol_arm.yaml", 0)
    doc = load_yaml_text((config / "learn_arm.yaml").read_text())
    doc["layout"] = {"outputs": ["alpha"], "ny": "auto", "nu": 2, "max_lag": 2}  # screened once for all three
    (tmp_path / "learn_arm.yaml").write_text(yaml.safe_dump(doc))
    out = tmp_path / "cmp"
    assert learn_main([str(bag), "--config", str(tmp_path / "learn_arm.yaml"), "--preset", "tiny", "--jobs", "1",
                       "--compare", "sngp,least_squares,sindy", "--out", str(out)]) == 0
    assert capsys.readouterr().err.count("lags ny 1 nu 2") == 1
    screens = [json.loads((out / m / "report" / "summary.json").read_text())["lag_screen"]
               for m in ("sngp", "least_squares", "sindy")]
    assert screens[0] == screens[1] == screens[2] and sum(bool(r.get("chosen")) for r in screens[0]) == 1
    doc = json.loads((out / "comparison.json").read_text())
    assert [r["method"] for r in doc["rows"]] == ["sngp", "least_squares", "sindy"]
    for r in doc["rows"]:
        method_dir = out / r["method"]
        summary = json.loads((method_dir / "report" / "summary.json").read_text())
        assert summary["data"] == json.loads((out / "sngp" / "report" / "summary.json").read_text())["data"]
        model = load_model(method_dir / "model.json")
        assert model.provenance["model_method"] == r["method"]
        policy = load_policy(method_dir / "policy.json")  # every row is a policy one could deploy
        assert policy.plant == "arm"
        # The figures in the table are the run's own: starts reached on the physical model, free-run error.
        assert r["starts_reached"] == sum(x["reached"] for x in summary["physical_check"])
        assert r["multistep"]["1s"]["alpha"] == model.provenance["multistep"]["1s"]["rmse"]["alpha"]
        assert r["multistep"]["1s"]["alpha"] > r["one_step_val_rmse"]["alpha"]  # errors add up over 20 steps
    text = (out / "comparison.md").read_text()
    assert "least_squares: " in text and "sindy: " in text and "SNGP here" in text
    assert learn_main([str(bag), "--config", str(config / "learn_arm.yaml"), "--compare", "sngp,neural",
                       "--out", str(tmp_path / "x")]) == 2


def test_the_lag_screen_finds_the_order_of_the_system_and_prefers_fewer_lags():
    from dataclasses import replace
    from pathlib import Path

    from symrl_learning.io.learn_config import load_config
    from symrl_learning.pipeline.lags import choose_layout

    def f3(y, k, u):  # a third-order system driven by u_k only: ny 3, nu 1
        return 1.2 * y[k] - 0.5 * y[k - 1] + 0.2 * y[k - 2] + 0.3 * u[k]

    rng = np.random.default_rng(4)
    episodes = []
    for e in range(3):
        u = rng.uniform(-1, 1, 299)
        y = [0.0, 0.0, 0.0]
        for k in range(2, 299):
            y.append(f3(y, k, u))
        episodes.append(Episode(np.array(y)[:, None], u, f"episode {e}", 0))
    cfg = load_config(Path(__file__).resolve().parents[1] / "config" / "learn_arm.yaml", "tiny")
    cfg = replace(cfg, lag_search=((1, 2, 3, 4), (1, 2, 3)))
    chosen, table = choose_layout(cfg, lambda lay: build_dataset(episodes, lay))
    assert (chosen.layout.ny, chosen.layout.nu) == (3, 1) and chosen.lag_search is None
    assert len(table) == 12 and sum(bool(r.get("chosen")) for r in table) == 1
    by = {(r["ny"], r["nu"]): r["val_rmse"]["alpha"] for r in table}
    assert by[(3, 1)] < 1e-10 and by[(4, 3)] < 1e-10  # more lags fit as well: parsimony chose
    assert by[(2, 1)] > 1e-3


@pytest.mark.parametrize("layout,expect", [
    ({"outputs": ["alpha"], "ny": "auto", "nu": 2, "max_lag": 0}, "layout.max_lag: must be an integer in 1..10"),
    ({"outputs": ["alpha"], "ny": 2, "nu": 2, "max_lag": 3}, "layout.max_lag: only with ny: auto or nu: auto"),
])
def test_bad_lag_searches_are_refused_by_name(tmp_path, layout, expect):
    from pathlib import Path

    import yaml

    from symrl_learning.io.learn_config import ConfigError, load_config

    doc = load_yaml_text((Path(__file__).resolve().parents[1] / "config" / "learn_arm.yaml").read_text())
    doc["layout"] = layout
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=expect.replace("(", r"\(")):
        load_config(tmp_path / "c.yaml")
    doc["layout"] = {"outputs": ["alpha"], "ny": "auto", "nu": 2}
    (tmp_path / "ok.yaml").write_text(yaml.safe_dump(doc))
    assert load_config(tmp_path / "ok.yaml").lag_search == ((1, 2, 3, 4), (2,))


def test_operon_where_installed_gives_a_symrl_expression(rows):
    pytest.importorskip("pyoperon")
    Xt, yt, Xv, yv = rows
    fit = fit_basis_model("operon", Fold(Xt, yt), Fold(Xv, yv), NAMES, ("mul", "add", "sub", "sin"), 2,
                          seconds=2, seed=1)
    expr, val, seconds = fit.expr, fit.val_rmse, fit.seconds
    # Two seconds of search on an easy target: far better than the mean, and reloadable text.
    assert val < 0.1 * np.std(yv) and seconds < 30
    assert [to_text(parse(t, 4)) for t in expr.feature_texts] == expr.feature_texts


def clipped_episodes(lo=0.0, hi=None, n=3, steps=300):
    """A second-order system whose output stops at a floor (and a ceiling): the hopper's foot at the ground."""
    rng = np.random.default_rng(7)
    episodes = []
    for e in range(n):
        u = rng.uniform(-1, 1, steps - 1)
        y = [0.2, 0.1]
        for k in range(1, steps - 1):
            g = 0.02 + 1.5 * y[k] - 0.7 * y[k - 1] + 0.3 * u[k] + 0.1 * u[k - 1] * y[k]
            y.append(float(np.clip(g, -np.inf if lo is None else lo, np.inf if hi is None else hi)))
        episodes.append(Episode(np.array(y)[:, None], u, f"episode {e}", 0))
    return episodes


@pytest.mark.parametrize("bounds", [(0.0, None), (None, 0.3), (0.0, 0.3)])
def test_a_bounded_output_is_fitted_inside_its_clip(bounds):
    layout = NarxLayout(("alpha",), 2, 2, "u")
    data = build_dataset(clipped_episodes(*bounds), layout)
    y = data.Y[:, 0]
    at = np.isclose(y, bounds[0]) if bounds[0] is not None else np.isclose(y, bounds[1])
    assert 0.1 < at.mean() < 0.7  # the limit is hit often: a smooth model cannot fit this
    train, val = data.split(2 / 3, 0)
    args = (Fold(train.X, train.Y[:, 0]), Fold(val.X, val.Y[:, 0]), layout.columns, (), 2)
    plain = fit_basis_model("least_squares", *args).val_rmse
    fit = fit_basis_model("least_squares", *args, bounds=bounds)
    expr, clipped = fit.expr, fit.val_rmse
    assert plain > 1e-3 and clipped < 1e-9, (plain, clipped)
    lo, hi = bounds
    pred = expr.predict(val.X)
    assert (lo is None or pred.min() >= lo) and (hi is None or pred.max() <= hi)
    # the file format's text, parsed back, predicts the same bits (nothing executed on loading)
    back = type(expr)(tuple(parse(to_text(f), 4) for f in expr.features), expr.coef, expr.intercept, expr.variables)
    assert np.array_equal(back.predict(val.X), pred)


def test_learn_refits_sngp_s_best_run_and_the_lag_screen_inside_model_bounds(tmp_path):
    from dataclasses import replace
    from pathlib import Path

    from symrl_learning.io.learn_config import load_config
    from symrl_learning.parallel import InlineExecutor
    from symrl_learning.pipeline.lags import choose_layout
    from symrl_learning.pipeline.learn import fit_process_model

    episodes = clipped_episodes()
    cfg = load_config(Path(__file__).resolve().parents[1] / "config" / "learn_arm.yaml", "tiny")
    cfg = replace(cfg, model=replace(cfg.model, functions=("mul", "add", "sub")))
    layout = NarxLayout(("alpha",), 2, 2, "u")
    train, val = build_dataset(episodes, layout).split(2 / 3, 0)
    plain = fit_process_model(replace(cfg, layout=layout), train, val, InlineExecutor()).model
    floor = replace(cfg.model, bounds={"alpha": (0.0, None)})
    bounded = fit_process_model(replace(cfg, layout=layout, model=floor), train, val, InlineExecutor()).model
    # At this tiny budget the gain depends on the seed: measured over config seeds 0-7, the bounded refit's
    # validation RMSE was 4.0x to 1366x below the plain one's (seed 0: 5.5x) with the pinned numerics of
    # sngp/kernels.py, 2.5x to 547x with the BLAS ones before; a plain fit stays near 0.02 (it cannot
    # express the floor). Pinned, seed 0's figure is the same on every machine.
    assert bounded.metrics["alpha"]["val_rmse"] < plain.metrics["alpha"]["val_rmse"] / 3
    assert bounded.predict(val.X).min() >= 0.0
    # The screen fits inside the clip too, so it sees the true order (ny 2, nu 2), not the floor's blur.
    screened, table = choose_layout(replace(cfg, lag_search=((1, 2, 3), (1, 2)), model=replace(floor, degree=2)),
                                    lambda lay: build_dataset(episodes, lay))
    assert (screened.layout.ny, screened.layout.nu) == (2, 2), table


@pytest.mark.parametrize("bounds,expect", [
    ({"beta": [0.0, None]}, "model.bounds: 'beta' is not an output"),
    ({"alpha": [None, None]}, "model.bounds.alpha: must be [low, high] with null"),
    ({"alpha": [1.0, 0.0]}, "model.bounds.alpha: low must be below high"),
    ({"alpha": ["a", 1.0]}, "model.bounds.alpha: bounds must be finite numbers or null"),
])
def test_bad_model_bounds_are_refused_by_name(tmp_path, bounds, expect):
    from pathlib import Path

    import yaml

    from symrl_learning.io.learn_config import ConfigError, load_config

    doc = load_yaml_text((Path(__file__).resolve().parents[1] / "config" / "learn_arm.yaml").read_text())
    doc["model"]["bounds"] = bounds
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=expect.replace("[", r"\[")):
        load_config(tmp_path / "c.yaml")
    doc["model"]["bounds"] = {"alpha": [0.0, None]}
    (tmp_path / "ok.yaml").write_text(yaml.safe_dump(doc))
    assert load_config(tmp_path / "ok.yaml").model.bounds == {"alpha": (0.0, None)}


def test_the_comparison_s_verdict_gives_the_error_ratio_of_every_output():
    from symrl_learning.report.summary import verdicts

    def row(method, y1, y2, reached, fit_s):
        return {"method": method, "one_step_val_rmse": {"y1": y1, "y2": y2}, "starts": 2, "starts_reached": reached,
                "fit_s": fit_s}

    # The hopper's case: least squares worse on y1, far better on y2; an exact SNGP fit divides nothing.
    text = verdicts([row("sngp", 1e-9, 0.0, 0, 250.0), row("least_squares", 1.5e-9, 6.7e-8, 0, 0.25)])[1]
    assert "AS GOOD as SNGP here" in text and "1.5x SNGP's on y1" in text and "SNGP's on y2" in text
    assert "fitted 1e+03x faster" in text


def test_bounds_that_leave_too_few_rows_inside_end_learn_with_a_message(simulated_bag, tmp_path, capsys):
    from pathlib import Path

    import yaml

    config = Path(__file__).resolve().parents[1] / "config"
    bag = tmp_path / "bag"
    simulated_bag(bag, "arm", config / "protocol_arm.yaml", 0)
    doc = load_yaml_text((config / "learn_arm.yaml").read_text())
    doc["model"]["bounds"] = {"alpha": [1.0e6, None]}  # no sample of the arm lies above 1e6 rad
    (tmp_path / "learn_arm.yaml").write_text(yaml.safe_dump(doc))
    rc = learn_main([str(bag), "--config", str(tmp_path / "learn_arm.yaml"), "--preset", "tiny", "--jobs", "1",
                     "--method", "least_squares", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and "model.bounds: only 0 rows lie strictly inside [1000000.0, None]" in err, err[-2000:]
    assert not (tmp_path / "out").exists()
