#!/usr/bin/env python3
"""The arm's swing-up (issue: swing-up), measured against its optimum: [-3, 3] V, which cannot lift the arm
straight up, to the upright alpha = pi, the angle wrapped.

  source scripts/env.sh
  python benchmarks/bench_swingup.py --out /tmp/swingup [--seeds 0 1 2] [--preset demo] [--jobs 2]
  python benchmarks/bench_swingup.py --preset tiny     # a smoke run: seed 0, learn_arm.yaml's tiny sizes on the
                                                       # swing-up config, a 90 x 61 grid

Per seed: the swing-up protocol recorded over ROS (plant_sim, excitation, recorder in lockstep;
config/protocol_arm_swingup.yaml), learn (config/learn_arm_swingup.yaml), and the selected policy on the
physical model from the 16 paper starts for 10 s (reach the upright within 10 s and stay within 0.1 rad
to the end: the config's physical_check).
Beside it, the optimum of the same task: dynamic programming on a grid of the arm's true state (angle,
velocity) with the same actions and reward (core/optimal.py), its greedy policy run on the exact plant.
No learner can beat that return; symrl's mean return is printed as a ratio to it.

The swing-up config has physical_check.start_at_rest: the starts are at rest, so the controller decides
from the first sample (the policy node's start_at_rest). A config without it sends the safe input while the
regressor window fills (one sample on the arm); the optimum is then computed under the same rule, as that
one step alone costs the arm's swing-up about a quarter of its optimal return (-29.0 against -23.0).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import common
import numpy as np

from symrl_learning.core.optimal import Grid, GridOptimum
from symrl_learning.core.value_inputs import ValueFunction
from symrl_learning.core.window import RegressorWindow
from symrl_learning.io.excitation_protocol import load_protocol
from symrl_learning.io.learn_config import load_config
from symrl_learning.io.policy_file import load_policy
from symrl_learning.io.yamlfile import load_yaml_text
from symrl_learning.pipeline.collect import collect, episode_samples
from symrl_learning.pipeline.evaluation import evaluate_starts
from symrl_learning.pipeline.learn import learn
from symrl_learning.pipeline.value_search import best_checked, greedy_policy
from symrl_learning.report.tables import markdown_table
from symrl_learning.sngp.model import SymbolicExpression
from symrl_plants.specs import ARM, make_plant

DURATION_S = 10.0
TARGET_RATIO, TARGET_SAMPLES = 1.25, 2000


def grid_of(text: str) -> Grid:
    try:
        a, v = (int(p) for p in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--grid: {text!r} is not ANGLESxVELOCITIES (e.g. 360x241)") from None
    return Grid(a, v)


def swingup_config(share: Path, preset: str):
    """learn_arm_swingup.yaml at ``preset`` ('paper': none); 'tiny', which it has not, is learn_arm.yaml's (its
    selection.check_top stays: at these sizes every V-function, V_0 = 0 too, is among its top 20; it judges on
    both of its model runs)."""
    config = share / "learn_arm_swingup.yaml"
    if preset == common.TINY:
        tiny = load_yaml_text((share / "learn_arm.yaml").read_text())["presets"][common.TINY]
        tiny.setdefault("selection", {})["models"] = tiny["model"]["n_runs"]  # fewer runs than the config judges on
        config = common.with_preset(config, common.TINY, tiny)
    return load_config(config, None if preset == "paper" else preset)


def main(argv=None) -> int:
    ap = common.learning_parser(__doc__, "demo")
    ap.add_argument("--grid", type=grid_of, help="the DP grid, ANGLESxVELOCITIES (default 360x241; tiny: 90x61)")
    ap.add_argument("--models", type=int, help="selection.models (default: the config's); with more than 1, "
                    "the V that check_top on the selected model alone picks is run beside it")
    args = common.sized(ap.parse_args(argv), {"seeds": [0, 1, 2], "grid": Grid()},
                        {"seeds": [0], "grid": Grid(90, 61)})
    if common.out_of(ap, args, "bench_swingup") is None:
        return 2
    common.print_machine()
    share = common.config_dir()
    cfg = swingup_config(share, args.preset)
    if args.models is not None:
        cfg = replace(cfg, selection=replace(cfg.selection, models=args.models))
    plant = make_plant("arm")
    n = int(round(DURATION_S / plant.ts))
    t0 = time.perf_counter()
    optimum = GridOptimum(plant, cfg.reward, cfg.actions, n, args.grid)
    wait = RegressorWindow.warmup(cfg.layout, cfg.input_delay, cfg.criterion.start_at_rest)
    best = optimum.runs(ARM.starts, wait)
    print(f"optimum (DP on a {args.grid.n_angle} x {args.grid.n_velocity} grid of angle x velocity, "
          f"{time.perf_counter() - t0:.1f} s): mean return {best.mean_return:.2f} over {n} steps "
          f"(the grid's own estimate {np.mean(best.bound):.2f})"
          + (f", with the first {wait} input(s) the safe one as the controller's are" if wait else ""), flush=True)
    protocol = share / "protocol_arm_swingup.yaml"
    rows, per_seed, one_model = [], {}, {}
    for seed in args.seeds:
        out = args.out / f"seed{seed}"
        t0 = time.perf_counter()
        bag = collect(out, "arm", protocol, "arm_swingup", seed)
        learn([bag], replace(cfg, seed=seed), out / "learn", args.jobs)
        criterion = replace(cfg.criterion, duration_s=DURATION_S, input_delay=0)
        policy = load_policy(out / "learn" / "policy.json").policy
        results, _ = evaluate_starts(plant, policy, ARM.starts, criterion)
        returns = np.array([r.cumulative_reward for r in results])
        per_seed[seed] = returns
        reached = sum(r.reached for r in results)
        samples = sum(int(k) for k in episode_samples(load_protocol(protocol, seed)).split(","))  # all recorded
        ratio = returns.mean() / best.mean_return
        slowest = max(math.inf if r.settle_time is None else r.settle_time for r in results)
        rows.append([seed, f"{reached} of 16", f"{slowest:.2f}", f"{returns.mean():.2f}", f"{ratio:.2f}", samples,
                     f"{time.perf_counter() - t0:.0f}"])
        line = (f"seed {seed}: {reached} of 16 reached, mean return {returns.mean():.2f} "
                f"({ratio:.2f}x the optimum), {samples} samples")
        if cfg.selection.models > 1:
            alone = one_model_choice(cfg, out / "learn", policy)
            res, _ = evaluate_starts(plant, alone, ARM.starts, criterion) if alone is not None else (results, None)
            got = (sum(r.reached for r in res), np.mean([r.cumulative_reward for r in res]) / best.mean_return)
            one_model[seed] = got
            rows[-1][2:2] = [f"{got[0]} of 16, {got[1]:.2f}x"]
            line += f"; check_top on the selected model alone: {got[0]} of 16, {got[1]:.2f}x"
        print(line, flush=True)
    print("\n## Per start: return over 10 s (the optimum, then each seed)\n")
    print(markdown_table(["start [rad]", "optimum"] + [f"seed {s}" for s in args.seeds],
                         [[f"{x[0]:.3f}", f"{best.returns[i]:.2f}"] + [f"{per_seed[s][i]:.2f}" for s in args.seeds]
                          for i, x in enumerate(ARM.starts)]))
    print("\n## Seeds\n")
    aside = ["one model (selection.models 1)"] if one_model else []
    print(markdown_table(["seed", f"reached ({cfg.selection.models} models)"] + aside
                         + ["slowest [s]", "mean return", "ratio to optimum", "samples", "wall [s]"], rows))
    ratios = [per_seed[s].mean() / best.mean_return for s in args.seeds]
    reached = [int(r[1].split()[0]) for r in rows]
    samples = max(r[-2] for r in rows)
    print(f"\nreached: 16 of 16 in {sum(n == 16 for n in reached)} of {len(reached)} seeds, median "
          f"{np.median(reached):g}, worst {min(reached)} (target 16 of 16 in at least 9 of 10 seeds)")
    if one_model:
        alone = [n for n, _ in one_model.values()]
        print(f"  check_top on the selected model alone, from the same runs: 16 of 16 in "
              f"{sum(n == 16 for n in alone)} of {len(alone)} seeds, worst {min(alone)}")
    print(f"return: median {np.median(ratios):.2f}x the optimum, worst {max(ratios):.2f}x (target <= {TARGET_RATIO}x)")
    print(f"data: {samples} samples (target <= {TARGET_SAMPLES})")
    return 0


def one_model_choice(cfg, learn_dir: Path, policy):
    """The policy ``selection.check_top`` would have selected judging on the selected model alone (ranked as
    value_search ranks), from learn_dir's summary and V-functions; None when that is the selected one."""
    summary = json.loads((learn_dir / "report" / "summary.json").read_text())
    checked = summary["selection"]["check_top"]
    pick = checked[best_checked([(i, [c["starts_reached_on_model"]]) for i, c in enumerate(checked)])]
    run, iteration = pick["run"], pick["iteration"]
    if (run, iteration) == (summary["selection"]["run"], summary["selection"]["iteration"]):
        return None
    for line in (learn_dir / "value_functions.jsonl").read_text().splitlines():
        doc = json.loads(line)
        if (doc["run"], doc["iteration"]) == (run, iteration):
            v = ValueFunction(SymbolicExpression.from_dict(doc["value"]), policy.value.inputs)
            return greedy_policy(cfg, policy.model, v, cfg.reward.bind(cfg.layout))
    raise ValueError(f"{learn_dir}/value_functions.jsonl: no V-function of run {run}, iteration {iteration}")


if __name__ == "__main__":
    sys.exit(main())
