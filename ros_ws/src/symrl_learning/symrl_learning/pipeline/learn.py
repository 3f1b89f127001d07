"""The learning pipeline: bags in, model.json and policy.json out (sections II-III of the paper). No ROS.

1. reads the Measurement topic of each bag and builds the NARX data set, split
   at resets and step gaps;
2. fits one SNGP process model per output, n_r runs, best on validation;
3. runs symbolic value iteration n_r times and scores every V-function on the
   symbolic model from the selection starts (value_search.py);
4. selects the best V-function and writes the policy;
5. checks the selected policy on the physical model when the plant has one,
   and writes a report (summary.json, summary.md, plots).

Everything is written into OUT.partial and renamed to OUT at the end, so an
interrupted learn leaves nothing that looks finished; re-running starts over.
The runs go through an executor (parallel/executor.py); the same seed and data
give the same artifacts whatever the executor and its number of workers.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from symrl_learning.core.model import SymbolicModel, free_run, multistep_rmse
from symrl_learning.core.narx import NarxData, build_dataset, split_episodes
from symrl_learning.core.vi import return_horizon
from symrl_learning.io.bags import is_incomplete, read_custom_data, read_measurements, recover_bag
from symrl_learning.io.jsonfile import write_json_atomic, write_text_atomic
from symrl_learning.io.learn_config import LearnConfig, model_rows, value_rows
from symrl_learning.io.model_file import save_model
from symrl_learning.io.policy_file import LoadedPolicy, policy_from_dict, policy_to_dict, save_policy
from symrl_learning.learners import bounded, fit_basis_model
from symrl_learning.parallel import make_executor
from symrl_learning.pipeline.evaluation import evaluate_starts, run_on_model
from symrl_learning.pipeline.lags import choose_layout
from symrl_learning.pipeline.provenance import code_version
from symrl_learning.pipeline.value_search import (
    baseline_returns,
    check_top,
    run_value_iteration,
    select,
    sngp_params,
)
from symrl_learning.report.expressions import readable
from symrl_learning.report.paper import PAPER, is_paper_task
from symrl_learning.report.plots import plot_reward_histogram, plot_runs
from symrl_learning.report.progress import fmt_duration, progress_bar
from symrl_learning.report.summary import learn_summary
from symrl_learning.sngp import fit_runs
from symrl_learning.sngp.model import SymbolicExpression
from symrl_learning.sngp.runs import rmse
from symrl_learning.sngp.search import Search
from symrl_plants.specs import spec_of


class LearnError(ValueError):
    pass


def log(msg: str) -> None:
    print(f"[learn] {msg}", file=sys.stderr, flush=True)


def stage_seed(seed: int, stage: int) -> int:
    return int(np.random.SeedSequence([seed, stage]).generate_state(1, np.uint32)[0])


# --- 1. data ------------------------------------------------------------
def read_bag(bag, cfg: LearnConfig, workdir: Path, i: int = 0):
    """The episodes of one bag (checked against the config), and what learn reports of it.

    A bag its recorder did not close (killed, a power cut) is recovered into
    ``workdir`` up to its last flush (io.bags.recover_bag), with a warning.
    """
    source, recovered = bag, None
    if is_incomplete(bag):
        source = Path(workdir) / f"recovered_{i}"
        recovered = recover_bag(bag, source)
        log(f"WARNING: {bag} is incomplete (its recorder did not close it): recovered "
            f"{sum(recovered.values())} messages up to its last flush ({recovered}); "
            "`recover BAG --out NEW` writes it as a complete bag")
    meas = read_measurements(source, cfg.topic)
    custom = {k: v for k, v in read_custom_data(source).items() if not k.startswith("recovered_")}
    if tuple(meas.names) != cfg.layout.outputs:
        raise LearnError(
            f"{bag} {cfg.topic}: outputs {list(meas.names)} do not fit the config's layout "
            f"{list(cfg.layout.outputs)} ({cfg.source})"
        )
    if custom.get("plant") and custom["plant"] != cfg.plant:
        raise LearnError(f"{bag}: recorded from plant {custom['plant']!r}, the config is for {cfg.plant!r}")
    eps = split_episodes(meas.step, meas.y, meas.u_applied, f"{bag} {cfg.topic}")
    info = {"bag": str(bag), "samples": len(meas), "episodes": len(eps), "custom_data": custom,
            "complete": check_episodes(bag, eps, custom.get("episode_samples")) if recovered is None
            else False, "recovered_messages": recovered}
    return eps, info


def model_data(episodes, cfg: LearnConfig, min_rows: int | None = None) -> tuple[NarxData, dict]:
    """The NARX rows of episodes with the model.domain rules applied; what the rules left out."""
    min_rows = cfg.min_rows if min_rows is None else min_rows
    data = build_dataset(episodes, cfg.layout, min_rows)
    keep, excluded = model_rows(cfg, data)
    if not keep.all():
        log(f"model rows: {int(keep.sum())} of {len(data)} kept ("
            + ", ".join(f"{rule}: {n} left out" for rule, n in excluded.items()) + ")")
        data = data.subset(np.flatnonzero(keep))
        if len(data) < min_rows:
            raise LearnError(f"{len(data)} NARX rows are left after the model's row rules {excluded}; "
                             f"at least {min_rows} needed ({cfg.source})")
    return data, excluded


@dataclass
class Loaded:
    """What ``load_data`` read: the rows to learn from and where they came from."""

    data: NarxData  # the NARX rows, the model rules applied, then ``subsample``d
    info: list[dict]  # per bag
    excluded: dict  # rows each model rule left out
    cfg: LearnConfig  # with its layout chosen from the data when its lags are ``auto``
    lag_table: list | None  # that choice (pipeline/lags.py); None: the layout as written
    full: NarxData  # the rows before ``subsample``: free runs need consecutive rows
    picked: np.ndarray  # row i of ``data`` is row picked[i] of ``full``


def load_data(bags, cfg: LearnConfig, workdir: Path) -> Loaded:
    """The NARX rows of the bags, the model.domain rules applied (then ``subsample``)."""
    episodes, info = [], []
    for i, bag in enumerate(bags):
        eps, bag_info = read_bag(bag, cfg, workdir, i)
        episodes += eps
        info.append(bag_info)
    lag_table = None
    if cfg.lag_search:  # each candidate on as many rows as the model will be fitted on (subsample)
        def rows_of(lay):
            rows = model_data(episodes, replace(cfg, layout=lay))[0]
            return rows.subset(subsample_rows(cfg, len(rows)))

        cfg, lag_table = choose_layout(cfg, rows_of)
        for row in lag_table:
            figs = ", ".join(f"{o} {e:.3e}" for o, e in row["val_rmse"].items()) if "val_rmse" in row else row["error"]
            log(f"lags ny {row['ny']} nu {row['nu']} ({row['regressors']} regressors): least-squares val RMSE "
                f"{figs}" + ("  <- chosen" if row.get("chosen") else ""))
    full, excluded = model_data(episodes, cfg)
    picked = subsample_rows(cfg, len(full))
    return Loaded(full.subset(picked), info, excluded, cfg, lag_table, full, picked)


def subsample_rows(cfg: LearnConfig, n: int) -> np.ndarray:
    """The rows ``subsample`` keeps of n (all of them without one): seeded, sorted."""
    if cfg.subsample is None or cfg.subsample >= n:
        return np.arange(n)
    rng = np.random.default_rng(stage_seed(cfg.seed, 0))
    return np.sort(rng.choice(n, cfg.subsample, replace=False))


def check_episodes(bag, episodes, expected: str | None) -> bool | None:
    """Whether a bag holds every sample its protocol gave (custom_data ``episode_samples``); warns if not.

    The plant's own first samples before the protocol's first reset may come first
    (an episode or two of a sample or so); they are not the protocol's. None: the bag
    does not say what to expect.
    """
    if not expected:
        return None
    want = [int(n) for n in expected.split(",")]
    got = [len(e.y) for e in episodes]
    got = got[len(got) - len(want):] if len(got) >= len(want) and all(n <= 2 for n in got[:len(got) - len(want)]) \
        else got
    if got == want:
        return True
    short = [(i, g, w) for i, (g, w) in enumerate(zip(got, want)) if g != w]
    where = (f"episode {short[0][0]} has {short[0][1]} samples, the protocol gave {short[0][2]}" if short
             else f"{len(got)} episodes, the protocol has {len(want)}")
    log(f"WARNING: {bag}: incomplete recording: {sum(got)} of {sum(want)} samples ({where}); "
        "learning from what it holds")
    return False


# --- 2. process model ----------------------------------------------------
def model_search(cfg: LearnConfig) -> Search:
    """The search each model run of ``fit_process_model`` runs (model.method sngp)."""
    from symrl_learning.sngp.regressor import SNGPRegressor  # scikit-learn: only where it is used

    return SNGPRegressor(**sngp_params(cfg.model, cfg.layout.columns, False)).search()


def fit_process_model(cfg: LearnConfig, train: NarxData, val: NarxData, executor, weights=None, start=None,
                      keep_states=False):
    """(the process model, each output's run times (s), each output's run states).

    ``weights``: (train, validation) row weights or None. SNGP only: ``start`` {output: [state structure
    per run]} continues those runs (a run without one, or beyond the list, starts afresh);
    ``keep_states``: return every run's final state so (else, and for the other methods: {})."""
    w_train, w_val = weights if weights is not None else (None, None)
    layout = cfg.layout
    s = cfg.model
    if s.method != "sngp":
        return (*_fit_library_model(cfg, train, val, weights), {})
    params = sngp_params(s, layout.columns, False)
    models, metrics, seconds, states = {}, {}, {}, {}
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
        if name in cfg.model_bounds:  # the best run's features, refitted inside the clip
            unbounded = val_rmse
            expr = bounded.refit(expr, train.X, train.Y[:, i], cfg.model_bounds[name], w_train)
            val_rmse = rmse(expr.predict(val.X), val.Y[:, i], w_val)
            train_rmse = rmse(expr.predict(train.X), train.Y[:, i], w_train)
            log(f"model {name}: the best run refitted inside model.bounds {list(cfg.model_bounds[name])}: "
                f"val RMSE {unbounded:.3e} -> {val_rmse:.3e}")
        models[name] = expr
        metrics[name] = _output_metrics(expr, train, val, i, w_train, val_rmse, train_rmse, list(runs.run_rmses))
        seconds[name] = [float(t) for t in runs.seconds]
        log(f"model {name}: best val RMSE {val_rmse:.3e}, median of the runs {runs.median_val_rmse:.3e}, "
            + _model_text(name, metrics[name]))
    return SymbolicModel(layout, models, metrics), seconds, states


def _fit_library_model(cfg: LearnConfig, train: NarxData, val: NarxData, weights=None):
    """The process model of a learner other than SNGP (model.method least_squares, sindy, operon): one fit
    per output."""
    w_train, w_val = weights if weights is not None else (None, None)
    layout, s = cfg.layout, cfg.model
    models, metrics, seconds = {}, {}, {}
    for i, name in enumerate(layout.outputs):
        expr, train_rmse, val_rmse, secs = fit_basis_model(
            s.method, train.X, train.Y[:, i], val.X, val.Y[:, i], layout.columns, s.functions, s.degree,
            w_train, w_val, seconds=s.operon_seconds, seed=stage_seed(cfg.seed, 1 + i),
            bounds=cfg.model_bounds.get(name), extra=s.features)
        models[name] = expr
        metrics[name] = _output_metrics(expr, train, val, i, w_train, val_rmse, train_rmse, [val_rmse])
        seconds[name] = [secs]
        log(f"model {name} ({s.method}, degree {s.degree}, {len(expr.features)} terms): val RMSE {val_rmse:.3e} "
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
    for label, steps in (("1s", max(1, int(round(1.0 / cfg.ts)))), ("selection_horizon", cfg.selection_horizon)):
        out[label] = multistep_rmse(model, data, starts, steps)
        figs = out[label]
        errs = ", ".join(f"{o} {e:.3g}" if e is not None else f"{o} -" for o, e in figs["rmse"].items())
        log(f"model free-run RMSE over {label.replace('_', ' ')} ({steps} steps, {figs['windows']} runs from "
            f"validation rows, {figs['diverged']} diverged): {errs}")
    return out


# --- 3, 4. value iteration and selection --------------------------------------
def search_value(cfg: LearnConfig, model, xi: np.ndarray, executor, v_start=None):
    """Value iteration on the rows ``xi`` (those in value.domain), every V scored on ``model``;
    ``v_start``: V_0 of every run (default 0).

    Returns the table of every V-function (value_search.select), the index of the
    selected one, its selection figures, the row mask used and each run's figures.
    """
    keep = value_rows(cfg, xi)
    if keep.sum() < cfg.min_rows:
        raise LearnError(f"{int(keep.sum())} training rows lie in value.domain {cfg.value_domain}; "
                         f"at least {cfg.min_rows} needed ({cfg.source})")
    log(f"value iteration on {int(keep.sum())} of {len(keep)} training rows"
        + (f" (value.domain {cfg.value_domain})" if cfg.value_domain else ""))
    seeds = [stage_seed(cfg.seed, 100 + r) for r in range(cfg.value.n_runs)]
    start_returns = None
    if cfg.value.start == "baseline" and v_start is None:  # (a relearn's warm start keeps the live V)
        t0 = time.monotonic()
        start_returns = baseline_returns(cfg, model, xi[keep])
        log(f"value.start baseline: the {spec_of(cfg.plant).baseline} controller's discounted returns on the model "
            f"from {len(start_returns)} rows in {time.monotonic() - t0:.1f} s (from {start_returns.min():.4g} to "
            f"{start_returns.max():.4g}); each run fits its V_0 to them")
    results, vi_figures = run_value_iteration(cfg, model, xi[keep], executor, seeds, v_start, start_returns)
    table, best = select(results)
    if not math.isfinite(table[best][2]):
        raise LearnError("every V-function diverged on the symbolic model; no policy to select")
    checked = None
    if cfg.selection_check_top:
        best, checked = check_top(cfg, model, table, cfg.selection_check_top)
        log(f"selection.check_top: starts reached on the model (of {len(cfg.selection_outputs)}) by the "
            f"{len(checked)} best V-functions by reward: {' '.join(str(n) for _, n in checked)}; selected "
            f"number {[i for i, _ in checked].index(best) + 1}")
    r_best, j_best, score_best, v_best = table[best]
    if v_best.get("kind") == "zero":  # (a warm start's V_0 is the V it started from: a fair candidate)
        raise LearnError("the best V-function is V_0 = 0; value iteration found nothing better")
    horizon = cfg.selection_horizon
    selection = {
        "cumulative_reward": score_best,
        "median_reward": float(np.median([row[2] for row in table])),
        "run": r_best,
        "iteration": j_best,
        "n_value_functions": len(table),
        "horizon_steps": horizon,
        "definition": (f"Cumulative reward: the undiscounted sum of rho over {horizon} steps of the greedy "
                       f"policy on the symbolic model, from each of {len(cfg.selection_outputs)} starts at "
                       "rest, averaged over the starts."),
    }
    if start_returns is not None:
        baseline = spec_of(cfg.plant).baseline
        selection["value_start"] = {"baseline": baseline, "rows": len(start_returns),
                                    "steps": return_horizon(cfg.value.gamma),
                                    "generations": cfg.value.start_generations}
        selection["definition"] += (f" Each run's V_0 is fitted to the {baseline} controller's "
                                    "discounted returns on the model and is a candidate itself.")
    if checked is not None:
        selection["check_top"] = [{"run": table[i][0], "iteration": table[i][1], "cumulative_reward": table[i][2],
                                   "starts_reached_on_model": n} for i, n in checked]
        selection["definition"] += (f" Of the {len(checked)} best by it, the one reaching the most starts on the "
                                    f"model (within {cfg.check_reach_within_s:g} s, then within "
                                    f"{cfg.check_tolerance:g} of the reference to {cfg.check_duration_s:g} s) "
                                    "is selected; ties: the higher reward.")
    return table, best, selection, keep, vi_figures


# --- 5. physical check and report ------------------------------------------
def physical_check(cfg: LearnConfig, loaded: LoadedPolicy, report_dir: Path):
    spec = spec_of(cfg.plant)
    if spec is None or spec.model is None or not cfg.check_states:
        return None
    plant = spec.simulator()
    results, run = evaluate_starts(plant, loaded.policy, cfg.check_states, cfg.check_duration_s,
                                   cfg.check_tolerance, cfg.check_reach_within_s, plant_delay=cfg.input_delay,
                                   start_at_rest=cfg.check_start_at_rest)
    plot_runs(report_dir / "physical_check.png",
              [(f"x0={np.round(cfg.check_states[i][0], 2)}", run.t, run.y[i], run.u[i])
               for i in range(min(4, len(run)))],
              list(cfg.layout.outputs), cfg.reward.reference, title=f"{cfg.plant}: selected policy on the physical model")
    return [r.to_dict() for r in results]


def write_report(out: Path, cfg: LearnConfig, summary: dict, rewards: np.ndarray, model, loaded) -> None:
    rep = out / "report"
    rep.mkdir(exist_ok=True)
    plot_reward_histogram(rep / "rewards.png", rewards, summary["selection"]["cumulative_reward"], cfg.name)
    # The selected policy on the symbolic model.
    lay = cfg.layout
    run = run_on_model(loaded.policy, model, cfg.selection_outputs, cfg.selection_horizon, loaded.ts)
    plot_runs(rep / "policy_symbolic.png", [(f"start {i}", run.t, run.y[i], run.u[i]) for i in range(min(len(run), 6))],
              list(lay.outputs), cfg.reward.reference, title=f"{cfg.name}: selected policy on the symbolic model")
    # The symbolic model against the physical one on a free run under u = 0 (Figs. 3 and 6).
    spec = spec_of(cfg.plant)
    if spec is not None and spec.model is not None and spec.free_run_start is not None:
        plant = spec.simulator()
        n = int(round(3.0 / plant.ts))
        t = np.arange(n + 1) * plant.ts
        phys = plant.simulate(spec.free_run_start, np.zeros(n))
        y_phys = phys[:, list(plant.output_index)]
        y_sym = free_run(model, y_phys, np.zeros(n))
        plot_runs(rep / "model_free_run.png", [("physical", t, y_phys, np.zeros(n)), ("symbolic", t, y_sym, np.zeros(n))],
                  list(lay.outputs), None, title=f"{cfg.plant}: free run under u = 0, physical vs symbolic model")
        summary["model_free_run_rmse"] = {
            o: float(np.sqrt(np.nanmean((y_sym[:, i] - y_phys[:, i]) ** 2))) for i, o in enumerate(lay.outputs)}
    write_json_atomic(rep / "summary.json", summary)
    write_text_atomic(rep / "summary.md", learn_summary(summary))


# --- the pipeline ------------------------------------------------------------
def learn(bags, cfg: LearnConfig, out: Path, jobs: int = 1, executor=None, lag_table=None) -> dict:
    """Learn from ``bags`` into ``out``; the runs on ``executor`` (default: ``jobs`` local workers).

    ``lag_table``: the lag screen that chose ``cfg``'s layout already (``learn --compare`` screens once for
    every learner), reported as if this run had screened."""
    if executor is None:
        with make_executor(jobs) as executor:
            return learn(bags, cfg, out, executor=executor, lag_table=lag_table)
    t_start = time.monotonic()
    out = Path(out)
    if out.exists():
        raise LearnError(f"{out} exists; choose another --out or remove it")
    partial = out.with_name(out.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)  # a previous interrupted run: start over
    partial.mkdir(parents=True)

    loaded_data = load_data(bags, cfg, partial)
    data, data_info, excluded, cfg = loaded_data.data, loaded_data.info, loaded_data.excluded, loaded_data.cfg
    lag_table = loaded_data.lag_table if loaded_data.lag_table is not None else lag_table
    train_rows, val_rows = data.split_rows(cfg.train_fraction, cfg.split_seed)
    train, val = data.subset(train_rows), data.subset(val_rows)
    log(f"{len(data)} NARX rows from {len(bags)} bag(s): {len(train)} train, {len(val)} validation")

    model, model_seconds, _ = fit_process_model(cfg, train, val, executor)
    # Free runs step through consecutive rows: those of the data before subsampling.
    multistep = multistep_errors(cfg, model, loaded_data.full, loaded_data.picked[val_rows])
    provenance = {"bags": data_info, "config": cfg.source, "preset": cfg.preset, "seed": cfg.seed,
                  "model_method": cfg.model.method, "multistep": multistep, "code_version": code_version()}
    if lag_table is not None:
        provenance["lag_screen"] = lag_table
    model.provenance = provenance
    save_model(partial / "model.json", model)

    table, best, selection, keep, vi_figures = search_value(cfg, model, train.xi, executor)
    r_best, j_best, score_best, v_best = table[best]
    rewards = np.array([t[2] for t in table])
    doc = policy_to_dict(cfg.plant, cfg.ts, model, SymbolicExpression.from_dict(v_best), cfg.actions, cfg.value.gamma,
                         cfg.reward, selection, provenance, cfg.input_delay, cfg.input_limits)
    save_policy(partial / "policy.json", doc)
    loaded = policy_from_dict(doc, str(partial / "policy.json"))
    # Every V-function, one JSON line each (run, iteration, reward, expression).
    lines = [json.dumps({"run": r, "iteration": j, "cumulative_reward": score if math.isfinite(score) else None,
                         "value": vdict}) + "\n" for r, j, score, vdict in table]
    write_text_atomic(partial / "value_functions.jsonl", "".join(lines))
    log(f"selected V: run {r_best}, iteration {j_best}, cumulative reward {score_best:.4g} "
        f"(median {selection['median_reward']:.4g} over {len(table)} V-functions)")

    summary = {
        "name": cfg.name, "plant": cfg.plant, "preset": cfg.preset, "jobs": executor.n_workers,
        "data": {"rows": len(data), "train": len(train), "validation": len(val), "bags": data_info,
                 "excluded_rows": excluded},
        "layout": cfg.layout.to_dict(),
        "lag_screen": lag_table,
        "model": {o: {"best_val_rmse": m["val_rmse"], "median_val_rmse": float(np.median(m["run_rmses"])),
                      "runs": len(m["run_rmses"]), "run_rmses": m["run_rmses"],
                      "expression": model.models[o].text(), "readable": m.get("readable"),
                      "terms": len(model.models[o].features), "complexity": model.models[o].complexity}
                  for o, m in model.metrics.items()},
        "model_method": cfg.model.method,
        "multistep": multistep,
        "selection": selection,
        "value_iteration_rows": int(keep.sum()),
        # Where the time and memory go (not in the artifacts: these differ from run to run).
        "runs": {"model_run_s": model_seconds, "value_iteration_runs": vi_figures},
        "paper": PAPER.get(cfg.plant) if is_paper_task(cfg.plant, cfg.reward, cfg.actions) else None,
    }
    (partial / "report").mkdir(exist_ok=True)
    summary["physical_check"] = physical_check(cfg, loaded, partial / "report")
    summary["wall_time_s"] = time.monotonic() - t_start
    write_report(partial, cfg, summary, rewards, model, loaded)
    os.replace(partial, out)
    log(f"done in {fmt_duration(summary['wall_time_s'])}: {out}/model.json, {out}/policy.json, {out}/report/")
    return summary
