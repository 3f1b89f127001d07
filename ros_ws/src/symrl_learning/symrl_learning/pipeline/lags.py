"""NARX order from data (``layout: {ny: auto, nu: auto, max_lag: M}``): a least-squares screen. No ROS.

Every candidate layout (each auto lag from 1 to M) gets the cheap library
learner (least squares on model.degree monomials and the model's function set,
learners/) on its own rows (as many as ``subsample`` keeps), split as the config says; its score is the
geometric mean over outputs of the validation RMSE. The chosen layout is the
one with the fewest regressors among those within PARSIMONY of the best score
(more lags always fit a little better; a lag that buys under 5 % is not worth
a longer regressor for value iteration and the policy). The configured learner
then runs on the winner only. Layouts the reward cannot use (a difference term
needs ny >= 2) are not candidates.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from symrl_learning.core.narx import NarxError, NarxLayout
from symrl_learning.core.reward import RewardError
from symrl_learning.learners import Fold, fit_basis_model

PARSIMONY = 0.05
EXACT = 1e-10


def screen(cfg, rows_of) -> list[dict]:
    """One row per candidate layout: ny, nu, regressors, validation RMSE per output, score (or why not)."""
    ny_options, nu_options = cfg.lag_search
    table = []
    for ny in ny_options:
        for nu in nu_options:
            layout = NarxLayout(cfg.layout.outputs, ny, nu, cfg.layout.input_name)
            row = {"ny": ny, "nu": nu, "regressors": layout.n_regressors}
            try:
                cfg.reward.bind(layout)
                data = rows_of(layout)
            except (RewardError, NarxError) as err:
                table.append(dict(row, error=str(err)))
                continue
            train, val = data.split(cfg.train_fraction, cfg.split_seed)
            errs = {}
            for i, name in enumerate(layout.outputs):
                errs[name] = fit_basis_model("least_squares", Fold.of(train.X, train.Y[:, i]),
                                             Fold.of(val.X, val.Y[:, i]), layout.columns, cfg.model.functions,
                                             cfg.model.degree, bounds=cfg.model.bounds.get(name)).val_rmse
            score = float(np.exp(np.mean(np.log(np.maximum(list(errs.values()), 1e-300)))))
            scale = float(np.exp(np.mean(np.log(np.maximum(val.Y.std(axis=0), 1e-300)))))
            table.append(dict(row, val_rmse=errs, score=score if math.isfinite(score) else None, scale=scale))
    return table


def choose(table) -> int:
    """Index of the chosen row: the fewest regressors within PARSIMONY of the best score."""
    scored = [(i, r) for i, r in enumerate(table) if r.get("score") is not None]
    if not scored:
        raise NarxError("layout: no candidate lags gave a usable model: " +
                        "; ".join(f"ny {r['ny']} nu {r['nu']}: {r.get('error')}" for r in table))
    # An exact fit's error is rounding noise (1e-16 against 3e-16): below EXACT of the outputs'
    # spread, errors count as equal.
    best = max(min(r["score"] for _, r in scored), EXACT * min(r["scale"] for _, r in scored))
    near = [(r["regressors"], r["score"], i) for i, r in scored if r["score"] <= best * (1 + PARSIMONY)]
    return min(near)[2]


def choose_layout(cfg, rows_of):
    """(cfg with the chosen layout, the screen's table with the chosen row marked)."""
    table = screen(cfg, rows_of)
    k = choose(table)
    table[k]["chosen"] = True
    chosen = NarxLayout(cfg.layout.outputs, table[k]["ny"], table[k]["nu"], cfg.layout.input_name)
    return replace(cfg, layout=chosen, lag_search=None), table
