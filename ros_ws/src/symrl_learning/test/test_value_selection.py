"""Selection of one V-function (pipeline/value_search): by reward, and with ``selection.check_top`` by starts
reached on the model first. The two V-functions are real: the kept pair of data/limit_cycle/ (an online run's
running policy and the candidate that chattered about the reference, 0 of 16 starts on the plant)."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from symrl_learning.core.narx import Episode, NarxLayout, build_dataset
from symrl_learning.io.learn_config import load_config
from symrl_learning.io.policy_file import load_policy
from symrl_learning.parallel import InlineExecutor
from symrl_learning.pipeline.process_model import fit_process_model
from symrl_learning.pipeline.value_search import Candidate, check_top, select, symbolic_score

HERE = Path(__file__).resolve().parent
DATA = HERE / "data" / "limit_cycle"


def test_check_top_selects_the_v_that_reaches_the_starts_over_the_one_with_more_reward():
    cfg = load_config(HERE.parent / "config" / "learn_arm.yaml", "small")
    candidate = load_policy(DATA / "candidate.json").policy
    model = candidate.model  # both V-functions judged on the candidate's model, as one learn's table is
    chattering = json.loads((DATA / "candidate.json").read_text())["value"]
    steady = json.loads((DATA / "current.json").read_text())["value"]
    steady_policy = replace(candidate, value=load_policy(DATA / "current.json").policy.value)
    sel = cfg.selection
    scores = [symbolic_score(candidate, sel.initial_outputs, sel.horizon),
              symbolic_score(steady_policy, sel.initial_outputs, sel.horizon)]
    table, best = select({0: [(1, scores[0], chattering)], 1: [(1, scores[1], steady)]})
    assert best == 0 and table[1] == Candidate(1, 1, scores[1], steady)  # the reward prefers the chattering V
    best, checked = check_top(cfg, model, table, 2)
    assert best == 1  # the starts check does not
    (i0, [n0]), (i1, [n1]) = checked
    assert (i0, i1) == (0, 1) and n0 <= 2 and n1 >= 14  # measured: 0 and 16 of 16
    assert check_top(cfg, model, table, 1) == (0, [(0, [n0])])  # only the best by reward checked: it stays


def test_check_top_passes_over_v0_zero_among_the_best_by_reward():
    """V_0 = 0 has no expression; among the k best by reward it is passed over, not a crash after value iteration
    (a run's first candidate scored higher than its iterations on a tiny budget)."""
    cfg = load_config(HERE.parent / "config" / "learn_arm.yaml", "small")
    candidate = load_policy(DATA / "candidate.json").policy
    value = json.loads((DATA / "current.json").read_text())["value"]
    table = [Candidate(0, 0, 1.0, {"kind": "zero"}),
             Candidate(0, 1, symbolic_score(candidate, cfg.selection.initial_outputs, cfg.selection.horizon), value)]
    best, checked = check_top(cfg, candidate.model, table, 2)
    assert best == 1 and [i for i, _ in checked] == [1]


def test_the_judging_models_are_each_output_s_runs_in_order_of_validation_rmse():
    """selection.models: check_top judges on the selected model and the runners-up of its runs."""
    rng = np.random.default_rng(3)
    episodes = []
    for e in range(3):
        u, y = rng.uniform(-1, 1, 199), [0.2, 0.1]
        for k in range(1, 199):
            y.append(1.5 * y[k] - 0.7 * y[k - 1] + 0.3 * u[k] + 0.1 * np.sin(3 * y[k]))
        episodes.append(Episode(np.array(y)[:, None], u, f"episode {e}", 0))
    cfg = load_config(HERE.parent / "config" / "learn_arm.yaml", "tiny")
    layout = NarxLayout(("alpha",), 2, 2, "u")
    cfg = replace(cfg, layout=layout, model=replace(cfg.model, n_runs=3),
                  selection=replace(cfg.selection, check_top=2, models=3))
    train, val = build_dataset(episodes, layout).split(2 / 3, 0)
    fit = fit_process_model(cfg, train, val, InlineExecutor())
    assert len(fit.judges) == 3 and fit.judges[0] is fit.model
    runs = fit.model.metrics["alpha"]["run_rmses"]
    judged = [float(np.sqrt(np.mean((m.predict(val.X)[:, 0] - val.Y[:, 0]) ** 2))) for m in fit.judges]
    assert judged == sorted(judged) and np.allclose(judged, sorted(runs), rtol=1e-12)
    texts = {m.models["alpha"].text() for m in fit.judges}
    assert len(texts) == 3  # three different runs, not one model thrice
