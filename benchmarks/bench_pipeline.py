#!/usr/bin/env python3
"""The offline pipeline measured (issue 4): ROS-recorded bag -> learn -> physical check.

  source scripts/env.sh
  python benchmarks/bench_pipeline.py --plant arm --out DIR      # the paper's settings
  python benchmarks/bench_pipeline.py --plant hopper --preset small --seed 3 --out DIR
  python benchmarks/bench_pipeline.py --preset tiny              # a smoke run: the config's tiny preset

Records the paper's protocol through ROS (plant_sim + excitation + recorder),
learns at the given preset (default: the paper's settings), and prints the
learning summary (model RMSE best/median and cumulative rewards beside the
paper's, the selected policy on the physical model) with the wall times.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import common

from symrl_learning.io.learn_config import load_config
from symrl_learning.pipeline.collect import collect
from symrl_learning.pipeline.learn import learn
from symrl_learning.report.summary import learn_summary

TARGETS = {
    "arm": "model RMSE best/median vs 4.43e-3 / 1.02e-2; reward best/median vs -25.0 / -729; "
           "all 16 starts reach pi/4 within 5 s on the physical model; whole pipeline <= 10 min",
    "hopper": "model RMSE y1 2.30e-6 / 2.40e-6, y2 5.55e-6 / 1.11e-4; reward -3.79e3 / -3.95e3; "
              "keeps hopping for 10 s from the default and a ground-contact start",
}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plant", choices=["arm", "hopper"], default="arm")
    ap.add_argument("--preset", help="a preset of the config; default: the paper's settings")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", help="where it writes (required but with --preset tiny: a temporary folder)")
    ap.add_argument("--bag", help="reuse a recorded bag instead of recording one")
    args = ap.parse_args()
    if args.out is None:
        if args.preset != common.TINY:
            ap.error("--out is required")
        args.out = str(common.temp_out("bench_pipeline_"))
    common.print_machine()
    share = common.config_dir()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    bag = Path(args.bag) if args.bag else collect(out, args.plant, share / f"protocol_{args.plant}.yaml",
                                                  f"{args.plant}_paper", args.seed)
    t_rec = time.monotonic() - t0
    cfg = replace(load_config(share / f"learn_{args.plant}.yaml", args.preset), seed=args.seed)
    summary = learn([bag], cfg, out / "learn", args.jobs)
    total = time.monotonic() - t0
    print(learn_summary(summary))
    print(f"recording {t_rec:.0f} s, learning {summary['wall_time_s']:.0f} s, total {total:.0f} s "
          f"({args.jobs} jobs, {os.cpu_count()} cores)")
    print(f"targets: {TARGETS[args.plant]}")
    if summary.get("physical_check"):
        ok = sum(r["reached"] for r in summary["physical_check"])
        print(f"physical check: {ok}/{len(summary['physical_check'])} ok")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
