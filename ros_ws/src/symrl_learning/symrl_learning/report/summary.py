"""The Markdown reports: the learner's summary and the per-start results table. No ROS."""

from __future__ import annotations

import numpy as np

from symrl_learning.report.paper import CLAIM, PAPER
from symrl_learning.report.progress import fmt_duration
from symrl_learning.report.tables import markdown_table


def _state(x) -> str:
    return str(np.round(x, 3).tolist())


def results_table(results, plant_name: str) -> str:
    """Per-start results (StartResult dicts or objects) and a one-line summary beside the paper's claim."""
    rows = [r if isinstance(r, dict) else r.to_dict() for r in results]
    if rows and rows[0].get("baseline_reward") is not None:  # the hopper: keeps hopping, beside eq. (13)
        table = markdown_table(
            ["initial state", "keeps hopping", "cumulative reward", "eq. (13) heuristic's reward"],
            [[_state(r["initial_state"]), "yes" if r["reached"] else "NO", f"{r['cumulative_reward']:.4g}",
              f"{r['baseline_reward']:.4g}"] for r in rows])
    else:
        table = markdown_table(
            ["initial state", "reach & stay [s]", "steady-state error", "cumulative reward", "ok"],
            [[_state(r["initial_state"]), "never" if r["settle_time"] is None else f"{r['settle_time']:.2f}",
              f"{r['steady_state_error']:.3g}", f"{r['cumulative_reward']:.4g}", "yes" if r["reached"] else "NO"]
             for r in rows])
    ok = sum(r["reached"] for r in rows)
    claim = f" Paper: {CLAIM[plant_name]}." if plant_name in CLAIM else ""
    return f"{table}\n\nSummary: {ok} of {len(rows)} starts ok.{claim}"


def learn_summary(s: dict) -> str:
    """summary.md of a learn run, from its summary.json; the paper's figures only for the paper's plants."""
    paper = PAPER.get(s["plant"])
    d = s["data"]
    lines = [f"# {s['name']}: learning summary", "",
             f"Data: {d['rows']} NARX rows ({d['train']} train / {d['validation']} validation) from "
             f"{len(d['bags'])} bag(s). Preset: {s['preset'] or 'none (the config as written)'}. "
             f"Wall time {fmt_duration(s['wall_time_s'])} with {s['jobs']} worker(s).", "",
             "## Process model (validation RMSE over runs)", ""]
    header = ["output", "best", "median", "runs"]
    rows = [[o, f"{m['best_val_rmse']:.3e}", f"{m['median_val_rmse']:.3e}", m["runs"]] for o, m in s["model"].items()]
    if paper:
        header[3:3] = ["paper best", "paper median"]
        for row, o in zip(rows, s["model"]):
            pb, pm = paper["model_rmse"].get(o, (float("nan"), float("nan")))
            row[3:3] = [f"{pb:.3g}", f"{pm:.3g}"]
    lines += [markdown_table(header, rows), ""]
    sel = s["selection"]
    header = ["", "best (selected)", "median", "V-functions"]
    row = ["reward", f"{sel['cumulative_reward']:.4g}", f"{sel['median_reward']:.4g}", sel["n_value_functions"]]
    if paper:
        header[3:3] = ["paper best", "paper median"]
        row[3:3] = [f"{paper['reward'][0]:.4g}", f"{paper['reward'][1]:.4g}"]
    lines += ["## V-functions (cumulative reward on the symbolic model)", "", sel["definition"], "",
              markdown_table(header, [row]), "", f"Selected: run {sel['run']}, iteration {sel['iteration']}.", ""]
    if s.get("physical_check"):
        lines += ["## Selected policy on the physical model", "", results_table(s["physical_check"], s["plant"]), ""]
    return "\n".join(lines) + "\n"
