"""The Markdown reports: the learner's summary and the per-start results table. No ROS."""

from __future__ import annotations

import numpy as np

from symrl_learning.report.paper import CLAIM
from symrl_learning.report.progress import fmt_duration
from symrl_learning.report.tables import markdown_table


def _state(x) -> str:
    return str(np.round(x, 3).tolist())


def results_table(results, plant_name: str, paper_task: bool = True) -> str:
    """Per-start results (StartResult dicts or objects) and a one-line summary, beside the paper's claim
    where the task is the paper's (report/paper.py: is_paper_task)."""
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
    claim = f" Paper: {CLAIM[plant_name]}." if paper_task and plant_name in CLAIM else ""
    return f"{table}\n\nSummary: {ok} of {len(rows)} starts ok.{claim}"


def online_table(history: list[dict], on_plant: str | None = None) -> str:
    """online.jsonl's decisions as a table; ``on_plant`` names a column of each candidate's starts reached
    (``candidate_on_plant``, where the learner judged candidates on a plant model)."""
    nan = float("nan")
    header = ["learnt from batches", "samples", "held-out error cand. / current", "reward cand. / current",
              "starts on the new model cand. / current", "decision", *([on_plant] if on_plant else []),
              "relearn [s]"]

    def on_model(h):
        return (f"{h.get('candidate_reached_on_new', '?')} / {h.get('current_reached_on_new', '-')} "
                f"of {h.get('model_check_starts', '?')}") if "candidate_reward" in h else ""

    def plant(h):
        p = h.get("candidate_on_plant") or {}
        return f"{p.get('reached', '?')} of {p.get('starts', '?')}"

    rows = [[f"1-{h['batch']}", h["samples"],
             f"{h.get('candidate_rmse_held_out', nan):.3g} / {h.get('current_rmse_held_out', nan):.3g}",
             f"{h.get('candidate_reward', nan):.4g} / {h.get('current_reward', nan):.4g}", on_model(h),
             h["decision"], *([plant(h)] if on_plant else []), f"{h['wall_s']:.0f}"] for h in history]
    return markdown_table(header, rows)


def multistep_text() -> str:
    return ("RMSE of the model simulated under the recorded inputs, each prediction feeding the next "
            "regressor, from validation rows (up to 200, evenly spread; the steps after a start are "
            "mostly training rows). Diverged: runs with a non-finite prediction, left out of the RMSE.")


def multistep_table(multistep: dict) -> str:
    outputs = list(next(iter(multistep.values()))["rmse"])
    rows = [[label.replace("_", " "), f["horizon"], f["windows"], f["diverged"],
             *(f"{f['rmse'][o]:.3e}" if f["rmse"][o] is not None else "-" for o in outputs)]
            for label, f in multistep.items()]
    return markdown_table(["over", "steps", "runs", "diverged", *outputs], rows)


def learn_summary(s: dict) -> str:
    """summary.md of a learn run, from its summary.json; the paper's figures only for the paper's tasks."""
    paper = s.get("paper")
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
    for o, m in s["model"].items():
        if m.get("readable"):
            lines += [f"{o}[k+1] = {m['readable']}", ""]
    if s.get("lag_screen"):
        outs = [o for r in s["lag_screen"] if "val_rmse" in r for o in r["val_rmse"]][:len(s["model"])]
        rows = [[r["ny"], r["nu"], r["regressors"],
                 *((f"{r['val_rmse'][o]:.3e}" for o in outs) if "val_rmse" in r else ["-"] * len(outs)),
                 "chosen" if r.get("chosen") else r.get("error", "")] for r in s["lag_screen"]]
        lines += ["## NARX order from the data (least-squares screen)", "",
                  markdown_table(["ny", "nu", "regressors", *(f"val RMSE {o}" for o in outs), ""], rows), ""]
    if s.get("model_method", "sngp") != "sngp":
        lines += [f"Learner: {s['model_method']} (one fit per output; 'runs' is 1).", ""]
    if s.get("multistep"):
        lines += ["## Process model, free run (multi-step error)", "", multistep_text(), "",
                  multistep_table(s["multistep"]), ""]
    sel = s["selection"]
    header = ["", "selected" if sel.get("check_top") else "best (selected)", "median", "V-functions"]
    row = ["reward", f"{sel['cumulative_reward']:.4g}", f"{sel['median_reward']:.4g}", sel["n_value_functions"]]
    if paper and paper.get("reward_horizon") == sel.get("horizon_steps"):  # the same sum, or none beside it
        header[3:3] = ["paper best", "paper median"]
        row[3:3] = [f"{paper['reward'][0]:.4g}", f"{paper['reward'][1]:.4g}"]
    lines += ["## V-functions (cumulative reward on the symbolic model)", "", sel["definition"], "",
              markdown_table(header, [row]), "", f"Selected: run {sel['run']}, iteration {sel['iteration']}.", ""]
    if sel.get("check_top"):
        lines += [markdown_table(["run", "iteration", "reward", "starts reached on the model"
                                  + (" (on each judging model)" if "starts_reached_on_models" in sel["check_top"][0] else "")],
                                 [[c["run"], c["iteration"], f"{c['cumulative_reward']:.4g}",
                                   " / ".join(map(str, c.get("starts_reached_on_models", [c["starts_reached_on_model"]])))]
                                  for c in sel["check_top"]]), ""]
    if s.get("physical_check"):
        lines += ["## Selected policy on the physical model", "", results_table(s["physical_check"], s["plant"], paper is not None),
                  ""]
    return "\n".join(lines) + "\n"


def _fmt(v, spec=".3e") -> str:
    return "-" if v is None else format(v, spec)


def comparison_md(doc: dict) -> str:
    """comparison.md of ``learn --compare``: one row per learner, and plainly whether a cheap one is as good."""
    rows = [r for r in doc["rows"] if "error" not in r or r["error"] is None]
    lines = [f"# {doc['name']}: model learners side by side", "",
             f"The same data, split and config (preset {doc['preset'] or 'none'}); each learner's model goes "
             "through value iteration and selection as in `learn`, and its policy is judged on the physical "
             "model where the plant has one. One-step: validation RMSE. Free run: " + multistep_text(), ""]
    if rows:
        outputs = list(rows[0]["one_step_val_rmse"])
        labels = list(rows[0]["multistep"])
        header = ["method", *(f"one-step {o}" for o in outputs),
                  *(f"free run {rows[0]['multistep_steps'][lab]} steps {o}" for lab in labels for o in outputs),
                  "fit [s] (runs)", "terms", "size", "reward (own model)", "starts reached"]
        baseline = any(r.get("baseline_rewards") for r in rows)
        if baseline:
            header.append("physical reward per start (heuristic's)")
        table = []
        for r in rows:
            table.append([r["method"], *(_fmt(r["one_step_val_rmse"][o]) for o in outputs),
                          *(_fmt(r["multistep"][lab][o]) + (f" ({r['multistep_diverged'][lab]} diverged)"
                                                             if r["multistep_diverged"][lab] else "")
                            for lab in labels for o in outputs),
                          f"{r['fit_s']:.2f} ({r['fit_runs']})", ", ".join(str(t) for t in r["terms"].values()),
                          ", ".join(str(c) for c in r["complexity"].values()), f"{r['cumulative_reward']:.4g}",
                          "-" if r["starts"] is None else f"{r['starts_reached']}/{r['starts']}"])
            if baseline:
                table[-1].append("; ".join(f"{p:.5g} ({b:.5g})" for p, b in zip(r.get("physical_rewards") or [],
                                                                          r.get("baseline_rewards") or [])) or "-")
        lines += [markdown_table(header, table), ""]
    for r in doc["rows"]:
        if r.get("error"):
            lines.append(f"- {r['method']}: no policy ({r['error']}).")
    lines += verdicts(doc["rows"])
    return "\n".join(lines) + "\n"


def verdicts(rows) -> list[str]:
    """Plain sentences: is each cheaper learner as good as SNGP (the reference) here?"""
    ok = {r["method"]: r for r in rows if not r.get("error")}
    ref = ok.get("sngp")
    if ref is None:
        return []
    out = [""]
    for name, r in ok.items():
        if name == "sngp":
            continue
        ratios = {o: r["one_step_val_rmse"][o] / max(ref["one_step_val_rmse"][o], 1e-300)  # an exact SNGP fit: 0
                  for o in ref["one_step_val_rmse"]}
        ratio = max(ratios.values())
        errors = (f"{ratio:.2g}x SNGP's" if len(ratios) == 1
                  else ", ".join(f"{x:.2g}x SNGP's on {o}" for o, x in ratios.items()))
        speed = ref["fit_s"] / r["fit_s"] if r["fit_s"] > 0 else float("inf")
        if ref["starts"] is not None:
            good = r["starts_reached"] >= ref["starts_reached"]
            judged = (f"its policy reaches {r['starts_reached']}/{r['starts']} starts on the physical model, "
                      f"SNGP's {ref['starts_reached']}/{ref['starts']}")
        else:
            good = ratio <= 1.0
            judged = "no physical model to judge a policy on; judged on one-step error"
        verdict = "AS GOOD as SNGP here" if good else "not as good as SNGP here"
        out.append(f"- {name}: {verdict}: {judged}; one-step error {errors}, "
                   f"fitted {speed:.3g}x faster.")
    return out
