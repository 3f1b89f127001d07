"""``learn --compare``: several model learners on the same data and split, side by side. No ROS.

Each method gets a whole learn run (model, value iteration on that model,
selection, the physical check where the plant has a model) in OUT/<method>/,
so every row of the comparison is a policy one could deploy. OUT/comparison.md
and comparison.json hold the table. Like ``learn``, everything is written under
OUT.partial and renamed at the end.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
from dataclasses import replace
from pathlib import Path

from symrl_learning.io.jsonfile import write_json_atomic, write_text_atomic
from symrl_learning.learners import METHODS, LearnerUnavailable
from symrl_learning.pipeline.data import load_data
from symrl_learning.pipeline.learn import LearnError, learn
from symrl_learning.report.summary import comparison_md

log = logging.getLogger(__name__)


def parse_methods(text: str) -> list[str]:
    methods = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if bad or not methods:
        raise LearnError(f"--compare {text!r}: give a comma-separated list of {list(METHODS)}")
    if len(set(methods)) != len(methods):
        raise LearnError(f"--compare {text!r}: a method is listed twice")
    return methods


def row_of(method: str, summary: dict | None, error: str | None = None) -> dict:
    """The comparison's figures of one learn summary (or of the error that stopped it)."""
    if summary is None:
        return {"method": method, "error": error}
    check = summary.get("physical_check")
    seconds = summary["runs"]["model_run_s"]
    return {
        "method": method,
        "one_step_val_rmse": {o: m["best_val_rmse"] for o, m in summary["model"].items()},
        "multistep": {label: f["rmse"] for label, f in summary["multistep"].items()},
        "multistep_steps": {label: f["horizon"] for label, f in summary["multistep"].items()},
        "multistep_diverged": {label: f["diverged"] for label, f in summary["multistep"].items()},
        # Fit time: the sum of the model runs' own wall times (SNGP: n_runs runs; the others: one fit).
        "fit_s": sum(sum(ts) for ts in seconds.values()),
        "fit_runs": sum(len(ts) for ts in seconds.values()),
        "terms": {o: m["terms"] for o, m in summary["model"].items()},
        "complexity": {o: m["complexity"] for o, m in summary["model"].items()},
        "cumulative_reward": summary["selection"]["cumulative_reward"],
        "starts_reached": None if not check else sum(r["reached"] for r in check),
        "starts": None if not check else len(check),
        # On the physical model, start by start; beside it the plant's heuristic where it has one (hopper: eq. 13).
        "physical_rewards": None if not check else [r["cumulative_reward"] for r in check],
        "baseline_rewards": None if not check or any(r.get("baseline_reward") is None for r in check)
        else [r["baseline_reward"] for r in check],
        "wall_s": summary["wall_time_s"],
    }


def compare(bags, cfg, methods, out: Path, executor) -> dict:
    out = Path(out)
    if out.exists():
        raise LearnError(f"{out} exists; choose another --out or remove it")
    partial = out.with_name(out.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    rows, lag_table = [], None
    if cfg.lag_search:  # once for every learner: the same layout, and the screen's minutes paid once
        with tempfile.TemporaryDirectory() as tmp:  # (where a bag cut short is recovered; each learn recovers its own)
            loaded = load_data(bags, cfg, Path(tmp))
        cfg, lag_table = loaded.cfg, loaded.lag_table
    for i, method in enumerate(methods, 1):
        log.info(f"compare {i}/{len(methods)}: model.method {method}")
        try:
            summary = learn(bags, replace(cfg, model=replace(cfg.model, method=method)), partial / method,
                            executor=executor, lag_table=lag_table)
            rows.append(row_of(method, summary))
        except (LearnError, LearnerUnavailable) as err:  # every V diverged, no pyoperon: a row that says so
            log.info(f"compare: {method}: {err}")
            rows.append(row_of(method, None, str(err)))
    doc = {"name": cfg.name, "plant": cfg.plant, "preset": cfg.preset, "methods": methods, "rows": rows}
    write_json_atomic(partial / "comparison.json", doc)
    write_text_atomic(partial / "comparison.md", comparison_md(doc))
    os.replace(partial, out)
    return doc
