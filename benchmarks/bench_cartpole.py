#!/usr/bin/env python3
"""The cart-pole (issue 26): swing the pole up from hanging and balance it, the cart on its +-1.5 m track,
measured against a reference optimum.

  source scripts/env.sh
  python benchmarks/bench_cartpole.py --out /tmp/cartpole [--seeds 0 1 2] [--preset demo] [--jobs 2]
  python benchmarks/bench_cartpole.py --preset tiny     # a smoke run: seed 0, the config's tiny preset, 4 starts

Per seed: protocol_cartpole.yaml recorded over ROS (plant_sim, excitation, recorder in lockstep), learn
(learn_cartpole.yaml), and the selected policy on the physical model from PILCO's starts (100 states drawn
from N(0, 0.1^2 I) around hanging at rest; symrl_plants.specs) for 10 s: a start counts when the pole is
within 0.2 rad of upright from 4 s on to the end and the cart never reaches an end stop (the config's
physical_check).
Beside it, the reference: a sampling model-predictive controller given the true dynamics, the same actions
and reward (core/sampling_mpc.py), run on the exact plant from the same starts; its return is one a
controller really gets, so a lower bound on the optimum. It is printed for two search sizes, to show how
far from converged it is.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace

import common
import numpy as np

from symrl_learning.core.sampling_mpc import SamplingMpc, run_mpc
from symrl_learning.io.excitation_protocol import load_protocol
from symrl_learning.io.learn_config import load_config
from symrl_learning.io.policy_file import load_policy
from symrl_learning.pipeline.collect import collect, episode_samples
from symrl_learning.pipeline.evaluation import evaluate_starts
from symrl_learning.pipeline.learn import learn
from symrl_learning.report.metrics import settle_time
from symrl_learning.report.tables import markdown_table
from symrl_plants.specs import CARTPOLE, make_plant

DURATION_S = 10.0
TARGET_REACHED, TARGET_RATIO, TARGET_SAMPLES, TARGET_LEARN_S = 95, 1.25, 1200, 600
# The reference's search: the one quoted, then a smaller one beside it (how far from converged).
MPC = SamplingMpc(horizon=20, n_mutations=256, n_random=256, planner_substeps=2)
MPC_SMALL = SamplingMpc(horizon=20, n_mutations=64, n_random=64, planner_substeps=2)


def reference(cfg, plant, starts, n: int, mpc: SamplingMpc, criterion):
    """The sampling MPC's runs from ``starts``, their mean return and how many the criterion counts."""
    t0 = time.perf_counter()
    runs = run_mpc(plant, cfg.reward.bind(cfg.layout), cfg.layout, cfg.actions, starts, n, mpc)
    err = cfg.reward.error(runs.y[:, :, cfg.layout.outputs.index(cfg.reward.output)])
    t = np.arange(n + 1) * plant.ts
    settled = np.array([criterion.reached(settle_time(t, e, criterion.tolerance)) for e in err])
    reached = int(np.sum(settled & criterion.inside(cfg.layout.outputs, runs.y)))
    return runs, reached, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = common.learning_parser(__doc__, "demo")
    args = common.sized(ap.parse_args(argv), {"seeds": [0, 1, 2], "starts": 100, "mpc": (MPC, MPC_SMALL)},
                        {"seeds": [0], "starts": 4, "mpc": (MPC_SMALL,)})
    if common.out_of(ap, args, "bench_cartpole") is None:
        return 2
    common.print_machine()
    share = common.config_dir()
    cfg = load_config(share / "learn_cartpole.yaml", None if args.preset == "paper" else args.preset)
    criterion = replace(cfg.criterion, duration_s=DURATION_S)
    plant = make_plant("cartpole")
    starts = CARTPOLE.starts[:args.starts]
    n = criterion.steps(plant.ts)
    best = None
    for mpc in args.mpc:
        runs, reached, took = reference(cfg, plant, starts, n, mpc, criterion)
        best = best or runs
        print(f"reference (sampling MPC on the true model, horizon {mpc.horizon}, "
              f"{1 + mpc.n_mutations + mpc.n_random} plans a step, {took:.0f} s): mean return "
              f"{runs.mean_return:.2f} over {n} steps, {reached} of {len(starts)} starts by the criterion", flush=True)
    protocol = share / "protocol_cartpole.yaml"
    rows, ratios, reached_all = [], [], []
    for seed in args.seeds:
        out = args.out / f"seed{seed}"
        bag = collect(out, "cartpole", protocol, "cartpole", seed)
        t0 = time.perf_counter()
        learn([bag], replace(cfg, seed=seed), out / "learn", args.jobs)
        learn_s = time.perf_counter() - t0
        results, _ = evaluate_starts(plant, load_policy(out / "learn" / "policy.json").policy, starts, criterion)
        returns = np.array([r.cumulative_reward for r in results])
        reached = sum(r.reached for r in results)
        samples = sum(int(k) for k in episode_samples(load_protocol(protocol, seed)).split(","))
        ratio = returns.mean() / best.mean_return
        ratios.append(ratio)
        reached_all.append(reached)
        rows.append([seed, f"{reached} of {len(starts)}", f"{returns.mean():.2f}", f"{ratio:.2f}", samples,
                     f"{learn_s:.0f}"])
        print(f"seed {seed}: {reached} of {len(starts)} reached, mean return {returns.mean():.2f} "
              f"({ratio:.2f}x the reference), {samples} samples, learn {learn_s:.0f} s", flush=True)
    print("\n## Seeds\n")
    print(markdown_table(["seed", "reached", "mean return", "ratio to reference", "samples", "learn [s]"], rows))
    scale = len(starts) / 100
    enough = sum(n >= TARGET_REACHED * scale for n in reached_all)
    print(f"\nreached: at least {TARGET_REACHED * scale:g} of {len(starts)} in {enough} of {len(reached_all)} seeds, "
          f"median {np.median(reached_all):g}, worst {min(reached_all)} (target: in every seed)")
    print(f"return: median {np.median(ratios):.2f}x the reference, worst {max(ratios):.2f}x "
          f"(target <= {TARGET_RATIO}x)")
    print(f"data: {max(r[4] for r in rows)} samples (target <= {TARGET_SAMPLES})")
    print(f"learn: slowest {max(float(r[5]) for r in rows):.0f} s (target <= {TARGET_LEARN_S} s at the demo preset)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
