"""Stage 5 of learning: the selected policy checked on the plant's simulation model, and the report
(summary.json, summary.md, plots). No ROS."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from symrl_learning.core.model import free_run
from symrl_learning.io.jsonfile import write_json_atomic, write_text_atomic
from symrl_learning.io.learn_config import LearnConfig
from symrl_learning.io.policy_file import LoadedPolicy
from symrl_learning.pipeline.evaluation import evaluate_starts, run_on_model
from symrl_learning.report.plots import plot_reward_histogram, plot_runs
from symrl_learning.report.summary import learn_summary
from symrl_plants.specs import spec_of


def physical_check(cfg: LearnConfig, loaded: LoadedPolicy, report_dir: Path):
    spec = spec_of(cfg.plant)
    if spec is None or spec.model is None or not cfg.check.initial_states:
        return None
    plant = spec.simulator()
    results, run = evaluate_starts(plant, loaded.policy, cfg.check.initial_states, cfg.criterion)
    plot_runs(report_dir / "physical_check.png",
              [(f"x0={np.round(cfg.check.initial_states[i][0], 2)}", run.t, run.y[i], run.u[i])
               for i in range(min(4, len(run)))],
              list(cfg.layout.outputs), cfg.reward.reference, title=f"{cfg.plant}: selected policy on the physical model")
    return [r.to_dict() for r in results]


def write_report(out: Path, cfg: LearnConfig, summary: dict, rewards: np.ndarray, model, loaded) -> None:
    rep = out / "report"
    rep.mkdir(exist_ok=True)
    plot_reward_histogram(rep / "rewards.png", rewards, summary["selection"]["cumulative_reward"], cfg.name)
    # The selected policy on the symbolic model.
    lay = cfg.layout
    run = run_on_model(loaded.policy, model, cfg.selection.initial_outputs, cfg.selection.horizon, loaded.ts)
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


