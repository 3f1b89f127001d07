"""Stage 2 of learning: the process model, one per output (SNGP's runs, or another learner), and its
free-run errors. No ROS."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from symrl_learning.core.model import SymbolicModel, multistep_rmse
from symrl_learning.core.narx import NarxData
from symrl_learning.io.learn_config import LearnConfig
from symrl_learning.learners import Fold, bounded, fit_basis_model
from symrl_learning.pipeline.stages import stage_seed
from symrl_learning.report.expressions import readable
from symrl_learning.report.progress import progress_bar
from symrl_learning.sngp import fit_runs
from symrl_learning.sngp.runs import rmse
from symrl_learning.sngp.search import Search

log = logging.getLogger(__name__)


def model_search(cfg: LearnConfig) -> Search:
    """The search each model run of ``fit_process_model`` runs (model.method sngp)."""
    from symrl_learning.sngp.regressor import SNGPRegressor  # scikit-learn: only where it is used

    return SNGPRegressor(**cfg.model.sngp_params(cfg.layout.columns)).search()


@dataclass
class ProcessFit:
    """What ``fit_process_model`` gives."""

    model: SymbolicModel  # the process model: each output's best run on validation
    seconds: dict  # each output's run times (s)
    states: dict  # each output's run states (keep_states), else {}
    # selection.models of them, ``model`` first: the k-th of each output's k-th best run (what check_top
    # judges a V on: runs disagree where the data do not hold them)
    judges: list


def fit_process_model(cfg: LearnConfig, train: NarxData, val: NarxData, executor, weights=None, start=None,
                      keep_states=False) -> ProcessFit:
    """The process model of the config's method, and, for SNGP, its runners-up (``ProcessFit``).

    ``weights``: (train, validation) row weights or None. SNGP only: ``start`` {output: [state structure
    per run]} continues those runs (a run without one, or beyond the list, starts afresh);
    ``keep_states``: return every run's final state so (else, and for the other methods: {})."""
    w_train, w_val = weights if weights is not None else (None, None)
    layout = cfg.layout
    s = cfg.model
    if s.method != "sngp":
        model, seconds = _fit_library_model(cfg, train, val, weights)
        return ProcessFit(model, seconds, {}, [model])
    params = s.sngp_params(layout.columns)
    models, metrics, seconds, states = {}, {}, {}, {}
    ranked: dict[str, list] = {}  # per output: the runs' models, the best on validation first
    for i, name in enumerate(layout.outputs):
        runs_start = ((start or {}).get(name) or [])[:s.n_runs]
        runs_start = runs_start + [None] * (s.n_runs - len(runs_start)) if runs_start else None
        with progress_bar(f"model {name}", s.n_runs) as bar:
            def progress(p, bar=bar):
                bar.set_postfix_str(f"best val RMSE {p['best_val_rmse']:.3g}", refresh=False)
                bar.update(1)

            runs = fit_runs(train.X, train.Y[:, i], val.X, val.Y[:, i], n_runs=s.n_runs,
                            seed=stage_seed(cfg.seed, 1 + i), executor=executor, progress=progress,
                            sample_weight=w_train, val_sample_weight=w_val, keep_state=keep_states,
                            start=runs_start, **params)
        if keep_states:
            states[name] = runs.states
        best = runs.best
        expr, val_rmse, train_rmse = best.model_, runs.best_val_rmse, float(best.train_rmse_)
        if name in s.bounds:  # the best run's features, refitted inside the clip
            unbounded = val_rmse
            expr = bounded.refit(expr, train.X, train.Y[:, i], s.bounds[name], w_train)
            val_rmse = rmse(expr.predict(val.X), val.Y[:, i], w_val)
            train_rmse = rmse(expr.predict(train.X), train.Y[:, i], w_train)
            log.info(f"model {name}: the best run refitted inside model.bounds {list(s.bounds[name])}: "
                f"val RMSE {unbounded:.3e} -> {val_rmse:.3e}")
        order = np.argsort(np.where(np.isfinite(runs.val_rmse), runs.val_rmse, np.inf), kind="stable")
        ranked[name] = [expr] + [_bounded(cfg, name, runs.models[r].model_, train, i, w_train)
                                 for r in order[1:cfg.selection.models]]
        models[name] = expr
        metrics[name] = _output_metrics(expr, train, val, i, w_train, val_rmse, train_rmse, list(runs.run_rmses))
        seconds[name] = [float(t) for t in runs.seconds]
        log.info(f"model {name}: best val RMSE {val_rmse:.3e}, median of the runs {runs.median_val_rmse:.3e}, "
            + _model_text(name, metrics[name]))
    model = SymbolicModel(layout, models, metrics)
    judges = [model] + [SymbolicModel(layout, {name: ranked[name][k] for name in layout.outputs})
                        for k in range(1, cfg.selection.models)]
    return ProcessFit(model, seconds, states, judges)


def _bounded(cfg: LearnConfig, name: str, expr, train: NarxData, i: int, w_train):
    """A run's model of output ``name`` as the best run's is kept: refitted inside model.bounds if it has any."""
    bounds = cfg.model.bounds.get(name)
    return expr if bounds is None else bounded.refit(expr, train.X, train.Y[:, i], bounds, w_train)


def _fit_library_model(cfg: LearnConfig, train: NarxData, val: NarxData, weights=None):
    """The process model of a learner other than SNGP (model.method least_squares, sindy, operon): one fit
    per output."""
    w_train, w_val = weights if weights is not None else (None, None)
    layout, s = cfg.layout, cfg.model
    models, metrics, seconds = {}, {}, {}
    for i, name in enumerate(layout.outputs):
        fit = fit_basis_model(s.method, Fold.of(train.X, train.Y[:, i], w_train), Fold.of(val.X, val.Y[:, i], w_val),
                              layout.columns, s.functions, s.degree, seconds=s.operon_seconds,
                              seed=stage_seed(cfg.seed, 1 + i), bounds=s.bounds.get(name), extra=s.features)
        expr, train_rmse, val_rmse, secs = fit.expr, fit.train_rmse, fit.val_rmse, fit.seconds
        models[name] = expr
        metrics[name] = _output_metrics(expr, train, val, i, w_train, val_rmse, train_rmse, [val_rmse])
        seconds[name] = [secs]
        log.info(f"model {name} ({s.method}, degree {s.degree}, {len(expr.features)} terms): val RMSE {val_rmse:.3e} "
            f"in {secs:.2f} s, " + _model_text(name, metrics[name]))
    return SymbolicModel(layout, models, metrics), seconds


def _output_metrics(expr, train: NarxData, val: NarxData, i: int, w_train, val_rmse: float, train_rmse: float,
                    run_rmses: list) -> dict:
    """What model.json keeps of one output's fit (model_file.py checks each field on load)."""
    return {"val_rmse": val_rmse, "train_rmse": train_rmse, "run_rmses": run_rmses,
            "condition": expr.condition(train.X, w_train), "readable": readable(expr, val.X, val.Y[:, i])}


def _model_text(name: str, m: dict) -> str:
    """The end of learn's line for one output: its condition and its expression (clipped)."""
    c = m["condition"]
    return (f"condition {'inf (dependent regressors)' if c is None else f'{c:.3g}'}: "
            f"{name}[k+1] = {_clip(m['readable'])}")


def _clip(text: str, n: int = 300) -> str:
    return text if len(text) <= n else text[:n] + f" ... ({len(text)} characters; all of it in report/summary.md)"


MULTISTEP_WINDOWS = 200  # free runs per horizon, spread evenly over the validation rows


def multistep_errors(cfg: LearnConfig, model, data: NarxData, val_rows) -> dict:
    """The model's free-run error over 1 s and over the selection horizon, from validation rows."""
    starts = np.asarray(val_rows)[np.unique(np.linspace(0, len(val_rows) - 1, MULTISTEP_WINDOWS).astype(int))] \
        if len(val_rows) else np.asarray(val_rows, dtype=np.int64)
    out = {}
    for label, steps in (("1s", max(1, int(round(1.0 / cfg.ts)))), ("selection_horizon", cfg.selection.horizon)):
        out[label] = multistep_rmse(model, data, starts, steps)
        figs = out[label]
        errs = ", ".join(f"{o} {e:.3g}" if e is not None else f"{o} -" for o, e in figs["rmse"].items())
        log.info(f"model free-run RMSE over {label.replace('_', ' ')} ({steps} steps, {figs['windows']} runs from "
            f"validation rows, {figs['diverged']} diverged): {errs}")
    return out


