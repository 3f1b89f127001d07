"""learn: bags in, model.json and policy.json out (sections II-III of the paper).

    learn BAG [BAG ...] --config learn_arm.yaml --out DIR [--preset small] [--jobs N]

1. reads the Measurement topic of each bag (rosbags; no built messages needed)
   and builds the NARX data set, split at resets and step gaps;
2. fits one SNGP process model per output, n_r runs, best on validation;
3. runs symbolic value iteration n_r times, keeping every V-function;
4. simulates every V-function's greedy policy on the symbolic model from the
   selection starts and keeps the best (highest mean cumulative reward);
5. checks the selected policy on the physical model when the plant has one,
   and writes a report (summary.json, summary.md, plots).

Everything is written into DIR.partial and renamed to DIR at the end, so an
interrupted learn leaves nothing that looks finished; re-running starts over.
The same seed and data give the same artifacts whatever --jobs is.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from symrl_learning.artifacts import ArtifactError, ModelLayout, SymbolicModel, save_model, write_json_atomic
from symrl_learning.bag_io import BagError, read_custom_data, read_measurements
from symrl_learning.greedy import GreedyPolicy, simulate_on_model
from symrl_learning.learn_config import ConfigError, LearnConfig, SearchSettings, load_config, value_rows
from symrl_learning.narx import NarxData, NarxError, build_dataset, split_episodes
from symrl_learning.policy_file import policy_from_dict, policy_to_dict, save_policy
from symrl_learning.progress import Progress, fmt_duration
from symrl_learning.sngp import SNGPRegressor, fit_runs, worker_pool
from symrl_learning.vi import transitions, value_iteration

PAPER = {  # the paper's figures, for the report
    "arm": {"model_rmse": {"alpha": (4.43e-3, 1.02e-2)}, "reward": (-25.0, -729.0)},
    "hopper": {"model_rmse": {"y1": (2.30e-6, 2.40e-6), "y2": (5.55e-6, 1.11e-4)}, "reward": (-3.79e3, -3.95e3)},
    "pendulum": {"model_rmse": {"alpha": (3.96e-3, 5.14e-3)}, "reward": (-28.3, -869.0)},
}


class LearnError(ValueError):
    pass


def log(msg: str) -> None:
    print(f"[learn] {msg}", file=sys.stderr, flush=True)


def stage_seed(seed: int, stage: int) -> int:
    return int(np.random.SeedSequence([seed, stage]).generate_state(1, np.uint32)[0])


# --- 1. data ------------------------------------------------------------
def load_data(bags, cfg: LearnConfig) -> tuple[NarxData, list[dict]]:
    episodes, info = [], []
    for bag in bags:
        meas = read_measurements(bag, cfg.topic)
        custom = read_custom_data(bag)
        if tuple(meas.names) != cfg.layout.outputs:
            raise LearnError(
                f"{bag} {cfg.topic}: outputs {list(meas.names)} do not fit the config's layout "
                f"{list(cfg.layout.outputs)} ({cfg.source})"
            )
        if custom.get("plant") and custom["plant"] != cfg.plant:
            raise LearnError(f"{bag}: recorded from plant {custom['plant']!r}, the config is for {cfg.plant!r}")
        eps = split_episodes(meas.step, meas.y, meas.u_applied, f"{bag} {cfg.topic}")
        episodes += eps
        info.append({"bag": str(bag), "samples": len(meas), "episodes": len(eps), "custom_data": custom})
    data = build_dataset(episodes, cfg.layout, cfg.min_rows)
    if cfg.subsample is not None and cfg.subsample < len(data):
        rng = np.random.default_rng(stage_seed(cfg.seed, 0))
        data = data.subset(np.sort(rng.choice(len(data), cfg.subsample, replace=False)))
    return data, info


# --- 2. process model ----------------------------------------------------
def sngp_params(s: SearchSettings, generations: int, epoch_length: int, names, n_threads: int = 2) -> dict:
    return dict(
        population_size=s.population_size,
        n_generations=generations,
        epoch_length=epoch_length,
        n_threads=n_threads,
        max_depth=s.max_depth,
        n_features=s.n_features,
        function_set=s.functions,
        variable_names=list(names),
    )


def fit_process_model(cfg: LearnConfig, train: NarxData, val: NarxData, jobs: int) -> tuple[SymbolicModel, dict]:
    layout = ModelLayout.narx(cfg.layout.outputs, cfg.layout.ny, cfg.layout.nu)
    s = cfg.model
    params = sngp_params(s, s.n_epochs * s.epoch_length, s.epoch_length, layout.columns)
    models, metrics = {}, {}
    for i, name in enumerate(cfg.layout.outputs):
        bar = Progress(f"model {name}", s.n_runs)
        runs = fit_runs(
            train.X, train.Y[:, i], val.X, val.Y[:, i], n_runs=s.n_runs, seed=stage_seed(cfg.seed, 1 + i),
            n_jobs=jobs, progress=lambda p, bar=bar: bar.update(p["done"], f"best val RMSE {p['best_val_rmse']:.3g}"),
            **params,
        )
        best = runs.best
        models[name] = best
        metrics[name] = {
            "val_rmse": runs.best_val_rmse,
            "train_rmse": float(best.train_rmse_),
            "run_rmses": list(runs.run_rmses),
        }
        log(f"model {name}: best val RMSE {runs.best_val_rmse:.3e}, median {runs.median_val_rmse:.3e}: "
            f"{best.expression_[:160]}")
    return SymbolicModel(layout, models, metrics), metrics


# --- 3-4. value iteration and selection ------------------------------------
def _symbolic_score(policy: GreedyPolicy, xi0: np.ndarray, horizon: int) -> float:
    _, _, rewards = simulate_on_model(policy, xi0, horizon)
    score = float(np.mean(np.sum(rewards, axis=1)))
    return score if math.isfinite(score) else -math.inf


def _vi_run(job):
    """One value-iteration run: every V_j with its cumulative reward on the model."""
    (r, seed, model, cfg, xi, queue) = job
    lay = cfg.layout
    reward = cfg.reward.bind(lay)
    tr = transitions(model, lay, xi, cfg.actions, reward)
    s = cfg.value
    reg = SNGPRegressor(**sngp_params(s, s.generations_per_iteration, s.generations_per_iteration,
                                      lay.regressors, n_threads=1), random_state=seed)
    xi0 = np.array([lay.at_rest(y) for y in cfg.selection_outputs])

    def fit_next(x, targets, j):
        if j == 1:
            reg.fit(x, targets)
        else:
            reg.refit(targets)
        return SNGPRegressor.from_dict(reg.to_dict())

    def progress(j, bellman_rmse):
        if queue is not None:
            queue.put((r, j))

    values = value_iteration(tr, s.gamma, s.n_iterations, fit_next, progress)
    out = []
    for j, v in enumerate(values):
        policy = GreedyPolicy(lay, model, v, np.array(cfg.actions), reward, s.gamma, cfg.input_delay)
        out.append((j, _symbolic_score(policy, xi0, cfg.selection_horizon), v.to_dict()))
    return r, out


def run_value_iteration(cfg: LearnConfig, model: SymbolicModel, xi: np.ndarray, jobs: int):
    s = cfg.value
    seeds = [stage_seed(cfg.seed, 100 + r) for r in range(s.n_runs)]
    bar = Progress("value iteration", s.n_runs * s.n_iterations)
    results: dict[int, list] = {}
    best = -math.inf
    if jobs <= 1 or s.n_runs == 1:
        done = 0
        for r, seed in enumerate(seeds):
            _, out = _vi_run((r, seed, model, cfg, xi, None))
            results[r] = out
            done += s.n_iterations
            best = max(best, max(o[1] for o in out))
            bar.update(done, f"runs {r + 1}/{s.n_runs}, best reward {best:.4g}")
        return results
    with mp.Manager() as manager:
        queue = manager.Queue()
        with worker_pool(min(jobs, s.n_runs)) as pool:
            futures = [pool.submit(_vi_run, (r, seed, model, cfg, xi, queue)) for r, seed in enumerate(seeds)]
            pending = set(futures)
            iterations = 0
            while pending:
                while not queue.empty():
                    queue.get()
                    iterations += 1
                for f in [f for f in pending if f.done()]:
                    pending.discard(f)
                    r, out = f.result()
                    results[r] = out
                    best = max(best, max(o[1] for o in out))
                bar.update(min(iterations, bar.total - 1) if pending else bar.total,
                           f"runs {len(results)}/{s.n_runs}, best reward {best:.4g}")
                time.sleep(0.2)
    return results


# --- 5. report ------------------------------------------------------------
def code_version() -> str:
    try:
        here = Path(__file__).resolve().parent
        return subprocess.run(["git", "-C", str(here), "describe", "--always", "--dirty"],
                              capture_output=True, text=True, timeout=5).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def physical_check(cfg: LearnConfig, loaded, report_dir: Path):
    from symrl_learning.evaluation import evaluate_starts, plot_runs
    from symrl_plants.dynamics import PLANTS, make_plant

    if cfg.plant not in PLANTS or not cfg.check_states:
        return None
    plant = make_plant(cfg.plant)
    results, runs = evaluate_starts(plant, loaded.policy, cfg.check_states, cfg.check_duration_s, cfg.check_tolerance,
                                    plant_delay=cfg.input_delay)
    ref = cfg.reward.reference
    pick = [i for i, x in enumerate(cfg.check_states)][:4]
    plot_runs(report_dir / "physical_check.png",
              [(f"x0={np.round(cfg.check_states[i][0], 2)}", runs[i]) for i in pick],
              list(cfg.layout.outputs), ref, title=f"{cfg.plant}: selected policy on the physical model")
    return [r.to_dict() for r in results]


def write_report(out: Path, cfg: LearnConfig, summary: dict, rewards: np.ndarray, model, loaded, data_info):
    from symrl_learning.evaluation import plot_runs
    from symrl_learning.closed_loop import Run

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rep = out / "report"
    rep.mkdir(exist_ok=True)
    # Distribution of cumulative rewards over all V-functions.
    finite = rewards[np.isfinite(rewards)]
    fig, ax = plt.subplots(figsize=(7, 4))
    if len(finite):
        ax.hist(finite, bins=min(50, max(5, len(finite) // 5)))
    ax.axvline(summary["selection"]["cumulative_reward"], color="r", ls="--", label="selected")
    ax.set_xlabel("cumulative reward on the symbolic model")
    ax.set_ylabel("V-functions")
    ax.set_title(f"{cfg.name}: {len(rewards)} V-functions ({len(rewards) - len(finite)} diverged)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(rep / "rewards.png", dpi=110)
    plt.close(fig)
    # The selected policy on the symbolic model.
    lay = cfg.layout
    xi0 = np.array([lay.at_rest(y) for y in cfg.selection_outputs])
    ys, us, _ = simulate_on_model(loaded.policy, xi0, cfg.selection_horizon)
    t = np.arange(cfg.selection_horizon + 1) * loaded.ts
    runs = [(f"start {i}", Run(t, ys[i], us[i], np.empty((0,)))) for i in range(min(len(ys), 6))]
    plot_runs(rep / "policy_symbolic.png", runs, list(lay.outputs), cfg.reward.reference,
              title=f"{cfg.name}: selected policy on the symbolic model")
    # Symbolic model against the physical one on a free run (Figs. 3 and 6).
    from symrl_plants.dynamics import PLANTS, make_plant

    if cfg.plant in PLANTS:
        plant = make_plant(cfg.plant)
        x0 = {"arm": [math.pi / 2, 0.0], "hopper": list(plant.default_state)}[cfg.plant]
        n = int(round(3.0 / plant.ts))
        phys = plant.simulate(x0, np.zeros(n))
        y_phys = phys[:, list(plant.output_index)]
        y_sym = free_run_on_model(model, lay, y_phys, np.zeros(n))
        plot_runs(rep / "model_free_run.png",
                  [("physical", Run(np.arange(n + 1) * plant.ts, y_phys, np.zeros(n), phys)),
                   ("symbolic", Run(np.arange(n + 1) * plant.ts, y_sym, np.zeros(n), phys))],
                  list(lay.outputs), None, title=f"{cfg.plant}: free run under u = 0, physical vs symbolic model")
        summary["model_free_run_rmse"] = {
            o: float(np.sqrt(np.nanmean((y_sym[:, i] - y_phys[:, i]) ** 2))) for i, o in enumerate(lay.outputs)}
    write_json_atomic(rep / "summary.json", summary)
    tmp = rep / "summary.md.tmp"
    tmp.write_text(summary_markdown(summary), encoding="utf-8")
    os.replace(tmp, rep / "summary.md")


def free_run_on_model(model, lay, y_true, u):
    """Simulate the symbolic model from the first samples of a run under inputs u."""
    first = lay.first_row
    ys = [np.asarray(y_true[k], dtype=float) for k in range(first + 1)]
    us = list(u)
    for k in range(first, len(u)):
        xi = lay.regressor_at(np.array(ys), np.array(us), k)
        y = model.predict(np.r_[xi, us[k]][None])[0]
        ys.append(y if np.all(np.isfinite(y)) else np.full_like(y, np.nan))
    return np.array(ys)


def summary_markdown(s: dict) -> str:
    paper = PAPER.get(s["plant"], {})
    lines = [f"# {s['name']}: learning summary", "",
             f"Data: {s['data']['rows']} NARX rows ({s['data']['train']} train / {s['data']['validation']} "
             f"validation) from {len(s['data']['bags'])} bag(s). Preset: {s['preset'] or 'paper settings'}. "
             f"Wall time {fmt_duration(s['wall_time_s'])} with {s['jobs']} worker(s).", "",
             "## Process model (validation RMSE over runs)", "",
             "| output | best | median | paper best | paper median | runs |", "|---|---|---|---|---|---|"]
    for o, m in s["model"].items():
        pb, pm = paper.get("model_rmse", {}).get(o, (float("nan"), float("nan")))
        lines.append(f"| {o} | {m['best_val_rmse']:.3e} | {m['median_val_rmse']:.3e} | {pb:.3g} | {pm:.3g} | {m['runs']} |")
    sel = s["selection"]
    pr = paper.get("reward", (float("nan"), float("nan")))
    lines += ["", "## V-functions (cumulative reward on the symbolic model)", "",
              f"{sel['definition']}", "",
              "| | best (selected) | median | paper best | paper median | V-functions |", "|---|---|---|---|---|---|",
              f"| reward | {sel['cumulative_reward']:.4g} | {sel['median_reward']:.4g} | {pr[0]:.4g} | {pr[1]:.4g} | "
              f"{sel['n_value_functions']} |", "",
              f"Selected: run {sel['run']}, iteration {sel['iteration']}.", ""]
    if s.get("physical_check"):
        hopper = s["plant"] == "hopper"
        lines += ["## Selected policy on the physical model", ""]
        if hopper:
            lines += ["| initial state | keeps hopping | cumulative reward | eq. (13) heuristic's reward |",
                      "|---|---|---|---|"]
        else:
            lines += ["| initial state | reach & stay [s] | steady-state error | cumulative reward | ok |",
                      "|---|---|---|---|---|"]
        for r in s["physical_check"]:
            x0 = np.round(r["initial_state"], 3).tolist()
            if hopper:
                lines.append(f"| {x0} | {'yes' if r['reached'] else 'NO'} | {r['cumulative_reward']:.4g} | "
                             f"{r['heuristic_reward']:.4g} |")
            else:
                st = "never" if r["settle_time"] is None else f"{r['settle_time']:.2f}"
                lines.append(f"| {x0} | {st} | {r['steady_state_error']:.3g} | {r['cumulative_reward']:.4g} | "
                             f"{'yes' if r['reached'] else 'NO'} |")
        ok = sum(r["reached"] for r in s["physical_check"])
        lines += ["", f"{ok} of {len(s['physical_check'])} starts ok.", ""]
    return "\n".join(lines) + "\n"


# --- the pipeline ------------------------------------------------------------
def learn(bags, cfg: LearnConfig, out: Path, jobs: int = 1) -> dict:
    t_start = time.monotonic()
    out = Path(out)
    if out.exists():
        raise LearnError(f"{out} exists; choose another --out or remove it")
    partial = out.with_name(out.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)  # a previous interrupted run: start over
    partial.mkdir(parents=True)

    data, data_info = load_data(bags, cfg)
    train, val = data.split(cfg.train_fraction, cfg.split_seed)
    log(f"{len(data)} NARX rows from {len(bags)} bag(s): {len(train)} train, {len(val)} validation")

    model, metrics = fit_process_model(cfg, train, val, jobs)
    provenance = {"bags": data_info, "config": cfg.source, "preset": cfg.preset, "seed": cfg.seed,
                  "code_version": code_version()}
    model.provenance = provenance
    save_model(partial / "model.json", model)

    keep = value_rows(cfg, train.xi)
    if keep.sum() < cfg.min_rows:
        raise LearnError(f"{int(keep.sum())} training rows lie in value.domain {cfg.value_domain}; "
                         f"at least {cfg.min_rows} needed ({cfg.source})")
    log(f"value iteration on {int(keep.sum())} of {len(keep)} training rows"
        + (f" (value.domain {cfg.value_domain})" if cfg.value_domain else ""))
    results = run_value_iteration(cfg, model, train.xi[keep], jobs)
    table = [(r, j, score, vdict) for r in sorted(results) for (j, score, vdict) in results[r]]
    rewards = np.array([t[2] for t in table])
    order = sorted(range(len(table)), key=lambda i: (-table[i][2], table[i][0], table[i][1]))
    r_best, j_best, score_best, v_best = table[order[0]]
    if not math.isfinite(score_best):
        raise LearnError("every V-function diverged on the symbolic model; no policy to select")
    horizon = cfg.selection_horizon
    selection = {
        "cumulative_reward": score_best,
        "median_reward": float(np.median(rewards)),
        "run": r_best,
        "iteration": j_best,
        "n_value_functions": len(table),
        "horizon_steps": horizon,
        "definition": (f"Cumulative reward: the undiscounted sum of rho over {horizon} steps of the greedy "
                       f"policy on the symbolic model, from each of {len(cfg.selection_outputs)} starts at "
                       "rest, averaged over the starts."),
    }
    plant_ts = {"arm": 0.05, "pendulum": 0.05, "hopper": 0.002}.get(cfg.plant, float("nan"))
    value = SNGPRegressor.from_dict(v_best) if v_best.get("kind") != "zero" else None
    if value is None:
        raise LearnError("the best V-function is V_0 = 0; value iteration found nothing better")
    doc = policy_to_dict(cfg.plant, plant_ts, model, value, cfg.actions, cfg.value.gamma, cfg.reward,
                         selection, provenance, cfg.input_delay)
    save_policy(partial / "policy.json", doc)
    loaded = policy_from_dict(doc, str(partial / "policy.json"))
    # Every V-function, one JSON line each (run, iteration, reward, expression).
    with open(partial / "value_functions.jsonl", "w", encoding="utf-8") as f:
        for r, j, score, vdict in table:
            f.write(json.dumps({"run": r, "iteration": j, "cumulative_reward": score if math.isfinite(score) else None,
                                "value": vdict}) + "\n")
    log(f"selected V: run {r_best}, iteration {j_best}, cumulative reward {score_best:.4g} "
        f"(median {selection['median_reward']:.4g} over {len(table)} V-functions)")

    summary = {
        "name": cfg.name, "plant": cfg.plant, "preset": cfg.preset, "jobs": jobs,
        "data": {"rows": len(data), "train": len(train), "validation": len(val), "bags": data_info},
        "model": {o: {"best_val_rmse": m["val_rmse"], "median_val_rmse": float(np.median(m["run_rmses"])),
                      "runs": len(m["run_rmses"]), "run_rmses": m["run_rmses"],
                      "expression": model.models[o].expression_} for o, m in metrics.items()},
        "selection": selection,
        "value_iteration_rows": int(keep.sum()),
        "paper": PAPER.get(cfg.plant),
    }
    (partial / "report").mkdir(exist_ok=True)
    summary["physical_check"] = physical_check(cfg, loaded, partial / "report")
    summary["wall_time_s"] = time.monotonic() - t_start
    write_report(partial, cfg, summary, rewards, model, loaded, data_info)
    os.replace(partial, out)
    log(f"done in {fmt_duration(summary['wall_time_s'])}: {out}/model.json, {out}/policy.json, {out}/report/")
    return summary


@contextmanager
def _interrupt_on_signals():
    """SIGINT and SIGTERM stop learn the same way (KeyboardInterrupt: workers
    stopped, OUT.partial left unfinished), even when SIGINT came in ignored,
    as it does for a background job of a non-interactive shell."""

    def interrupt(signum, frame):
        raise KeyboardInterrupt(signal.Signals(signum).name)

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="learn", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bags", nargs="+", help="rosbag2 MCAP bag directories")
    ap.add_argument("--config", required=True, help="symrl.learn/1 YAML (config/learn_*.yaml)")
    ap.add_argument("--out", required=True, help="output directory (must not exist)")
    ap.add_argument("--preset", help="a preset of the config (e.g. small); default: the paper's settings")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: all cores)")
    ap.add_argument("--seed", type=int, help="overrides the config's seed")
    args = ap.parse_args(argv)
    try:
        cfg = load_config(args.config, args.preset)
        if args.seed is not None:
            from dataclasses import replace

            cfg = replace(cfg, seed=args.seed)
        with _interrupt_on_signals():
            summary = learn(args.bags, cfg, Path(args.out), max(1, args.jobs))
    except (ConfigError, BagError, NarxError, LearnError, ArtifactError) as err:
        print(f"learn: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("learn: interrupted; nothing finished was written", file=sys.stderr)
        return 130
    print(summary_markdown(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
