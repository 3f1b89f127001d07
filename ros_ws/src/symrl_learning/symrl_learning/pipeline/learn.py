"""The learning pipeline: bags in, model.json and policy.json out (sections II-III of the paper). No ROS.

1. reads the Measurement topic of each bag and builds the NARX data set, split
   at resets and step gaps (data.py);
2. fits one SNGP process model per output, n_r runs, best on validation
   (process_model.py);
3. runs symbolic value iteration n_r times and scores every V-function on the
   symbolic model from the selection starts (value_search.py);
4. selects the best V-function and writes the policy;
5. checks the selected policy on the physical model when the plant has one,
   and writes a report (summary.json, summary.md, plots: learn_report.py).

Everything is written into OUT.partial and renamed to OUT at the end, so an
interrupted learn leaves nothing that looks finished; re-running starts over.
The runs go through an executor (parallel/executor.py); the same seed and data
give the same artifacts whatever the executor and its number of workers.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import time
from pathlib import Path

import numpy as np

from symrl_learning.io.jsonfile import write_text_atomic
from symrl_learning.io.learn_config import LearnConfig
from symrl_learning.io.model_file import save_model
from symrl_learning.io.policy_file import policy_from_dict, policy_to_dict, save_policy
from symrl_learning.parallel import make_executor
from symrl_learning.pipeline.data import load_data
from symrl_learning.pipeline.learn_report import physical_check, write_report
from symrl_learning.pipeline.process_model import fit_process_model, multistep_errors
from symrl_learning.pipeline.provenance import code_version
from symrl_learning.pipeline.stages import LearnError
from symrl_learning.pipeline.value_search import search_value
from symrl_learning.report.paper import PAPER, is_paper_task
from symrl_learning.report.progress import fmt_duration
from symrl_learning.sngp.model import SymbolicExpression

__all__ = ["LearnError", "learn"]

log = logging.getLogger(__name__)


def learn(bags, cfg: LearnConfig, out: Path, jobs: int = 1, executor=None, lag_table=None) -> dict:
    """Learn from ``bags`` into ``out``; the runs on ``executor`` (default: ``jobs`` local workers).

    ``lag_table``: the lag screen that chose ``cfg``'s layout already (``learn --compare`` screens once for
    every learner), reported as if this run had screened."""
    if executor is None:
        with make_executor(jobs) as executor:
            return learn(bags, cfg, out, executor=executor, lag_table=lag_table)
    t_start = time.monotonic()
    out = Path(out)
    partial = _fresh_partial(out)
    loaded_data = load_data(bags, cfg, partial)
    data, cfg = loaded_data.data, loaded_data.cfg
    lag_table = loaded_data.lag_table if loaded_data.lag_table is not None else lag_table
    train_rows, val_rows = data.split_rows(cfg.train_fraction, cfg.split_seed)
    train, val = data.subset(train_rows), data.subset(val_rows)
    log.info(f"{len(data)} NARX rows from {len(bags)} bag(s): {len(train)} train, {len(val)} validation")

    fit = fit_process_model(cfg, train, val, executor)
    model, model_seconds = fit.model, fit.seconds
    # Free runs step through consecutive rows: those of the data before subsampling.
    multistep = multistep_errors(cfg, model, loaded_data.full, loaded_data.picked[val_rows])
    provenance = {"bags": loaded_data.info, "config": cfg.source, "preset": cfg.preset, "seed": cfg.seed,
                  "model_method": cfg.model.method, "multistep": multistep, "code_version": code_version()}
    if lag_table is not None:
        provenance["lag_screen"] = lag_table
    model.provenance = provenance
    save_model(partial / "model.json", model)

    found = search_value(cfg, model, train.xi, executor, judges=fit.judges)
    loaded = _write_policy(partial, cfg, model, found, provenance)
    summary = {
        "name": cfg.name, "plant": cfg.plant, "preset": cfg.preset, "jobs": executor.n_workers,
        "data": {"rows": len(data), "train": len(train), "validation": len(val), "bags": loaded_data.info,
                 "excluded_rows": loaded_data.excluded},
        "layout": cfg.layout.to_dict(),
        "lag_screen": lag_table,
        "model": _model_summary(model),
        "model_method": cfg.model.method,
        "multistep": multistep,
        "selection": found.selection,
        "value_iteration_rows": int(found.rows.sum()),
        # Where the time and memory go (not in the artifacts: these differ from run to run).
        "runs": {"model_run_s": model_seconds, "value_iteration_runs": found.run_figures},
        "paper": PAPER.get(cfg.plant) if is_paper_task(cfg.plant, cfg.reward, cfg.actions) else None,
    }
    (partial / "report").mkdir(exist_ok=True)
    summary["physical_check"] = physical_check(cfg, loaded, partial / "report")
    summary["wall_time_s"] = time.monotonic() - t_start
    write_report(partial, cfg, summary, np.array([c.score for c in found.table]), model, loaded)
    os.replace(partial, out)
    log.info(f"done in {fmt_duration(summary['wall_time_s'])}: {out}/model.json, {out}/policy.json, {out}/report/")
    return summary


def _fresh_partial(out: Path) -> Path:
    """OUT.partial, empty: everything is written there and renamed to OUT at the end."""
    if out.exists():
        raise LearnError(f"{out} exists; choose another --out or remove it")
    partial = out.with_name(out.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)  # a previous interrupted run: start over
    partial.mkdir(parents=True)
    return partial


def _write_policy(partial: Path, cfg: LearnConfig, model, found, provenance: dict):
    """policy.json of the selected V and value_functions.jsonl of every V; the policy as loaded back."""
    chosen, selection = found.selected, found.selection
    doc = policy_to_dict(cfg.plant, cfg.ts, model, SymbolicExpression.from_dict(chosen.value), cfg.actions,
                         cfg.value.gamma, cfg.reward, selection, provenance, cfg.input_delay, cfg.input_limits)
    save_policy(partial / "policy.json", doc)
    # Every V-function, one JSON line each (run, iteration, reward, expression).
    lines = [json.dumps({"run": c.run, "iteration": c.iteration,
                         "cumulative_reward": c.score if math.isfinite(c.score) else None, "value": c.value}) + "\n"
             for c in found.table]
    write_text_atomic(partial / "value_functions.jsonl", "".join(lines))
    log.info(f"selected V: run {chosen.run}, iteration {chosen.iteration}, cumulative reward {chosen.score:.4g} "
             f"(median {selection['median_reward']:.4g} over {len(found.table)} V-functions)")
    return policy_from_dict(doc, str(partial / "policy.json"))


def _model_summary(model) -> dict:
    return {o: {"best_val_rmse": m["val_rmse"], "median_val_rmse": float(np.median(m["run_rmses"])),
                "runs": len(m["run_rmses"]), "run_rmses": m["run_rmses"],
                "expression": model.models[o].text(), "readable": m.get("readable"),
                "terms": len(model.models[o].features), "complexity": model.models[o].complexity}
            for o, m in model.metrics.items()}
