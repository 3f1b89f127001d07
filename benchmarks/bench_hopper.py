#!/usr/bin/env python3
"""The hopper's learnt policy against the paper's eq. (13) heuristic (issue: model learners), seed by seed.

  source scripts/env.sh
  python benchmarks/bench_hopper.py --out /tmp/hopper [--seeds 0 1 2] [--preset story] [--bag BAG] [--jobs 2]
  python benchmarks/bench_hopper.py --preset tiny [--bag BAG]   # a smoke run: seed 0, learn_hopper.yaml's tiny

Per seed: the paper's hopper protocol recorded over ROS (plant_sim, excitation, recorder in lockstep;
config/protocol_hopper.yaml; or one --bag for every seed), learn (config/learn_hopper.yaml at --preset),
and learn's physical check: the selected policy on the physical model for 10 s from both of the paper's
starts (the default state and a ground contact), beside eq. (13) from the same starts. The target: more reward than the heuristic
from both starts, in every seed.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import common
import numpy as np

from symrl_learning.io.learn_config import load_config
from symrl_learning.pipeline.collect import collect
from symrl_learning.pipeline.learn import learn
from symrl_learning.report.tables import markdown_table
from symrl_plants.specs import HOPPER

DURATION_S = 10.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, help="where the runs write (required but with --preset tiny: a temporary one)")
    common.add_seeds(ap)
    common.add_preset(ap, "story", learn=True)
    ap.add_argument("--bag", type=Path, help="learn every seed from this bag instead of recording one per seed")
    common.add_jobs(ap)
    args = common.sized(ap.parse_args(argv), {"seeds": [0, 1, 2]}, {"seeds": [0]})
    if common.out_of(ap, args, "bench_hopper") is None:
        return 2
    if args.bag is not None and not (args.bag / "metadata.yaml").exists():
        print(f"bench_hopper: --bag {args.bag} is not a closed rosbag2 folder (no metadata.yaml)", file=sys.stderr)
        return 2
    common.print_machine()
    share = common.config_dir()
    cfg = load_config(share / "learn_hopper.yaml", None if args.preset == "paper" else args.preset)
    if [list(x) for x in cfg.check.initial_states] != [list(x) for x in HOPPER.starts] or \
            cfg.criterion.duration_s != DURATION_S:
        print(f"bench_hopper: preset {args.preset}'s physical_check is not the paper's two starts over "
              f"{DURATION_S:g} s", file=sys.stderr)
        return 2
    rows, gains = [], []
    for seed in args.seeds:
        out = args.out / f"seed{seed}"
        t0 = time.perf_counter()
        bag = args.bag or collect(out, "hopper", share / "protocol_hopper.yaml", "hopper_paper", seed)
        # learn's physical check is the judge: the policy and eq. (13) from the paper's starts for 10 s
        results = learn([bag], replace(cfg, seed=seed), out / "learn", args.jobs)["physical_check"]
        gain = [(r["cumulative_reward"] - r["baseline_reward"]) / abs(r["baseline_reward"]) for r in results]
        gains.append(gain)
        hops = all(r["reached"] for r in results)
        rows.append([seed, "yes" if hops else "no"]
                    + [f"{r['cumulative_reward']:.0f} ({r['baseline_reward']:.0f}, {100 * g:+.2f} %)"
                       for r, g in zip(results, gain)]
                    + [f"{time.perf_counter() - t0:.0f}"])
        print(f"seed {seed}: " + ", ".join(f"{100 * g:+.2f} %" for g in gain) + " against eq. (13)", flush=True)
    starts = [str(list(s)) for s in HOPPER.starts]
    print(f"\n## Reward over {DURATION_S:g} s on the physical model (preset {args.preset}; eq. (13)'s, and the "
          "difference)\n")
    print(markdown_table(["seed", "keeps hopping"] + starts + ["wall [s]"], rows))
    gains = np.array(gains)
    both = int(np.sum(np.all(gains > 0, axis=1)))
    print(f"\nmore reward than eq. (13) from both starts: {both} of {len(args.seeds)} seeds (target: all)")
    print("median gain per start: " + ", ".join(f"{s} {100 * g:+.2f} %" for s, g in zip(starts, np.median(gains, 0))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
