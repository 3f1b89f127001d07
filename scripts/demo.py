#!/usr/bin/env python3
"""The whole story on the simulated arm: collect -> record -> learn -> control.

  scripts/demo.sh                   the default preset (about 10 min on 2 cores)
  scripts/demo.sh --paper           the paper's settings (Tables I and II)
  scripts/demo.sh --preset tiny     plumbing only (seconds of learning)

1. starts plant_sim (arm, lockstep), the excitation node with the paper's arm
   protocol and a recorder, as processes; waits for the protocol to finish;
2. the bag is in OUT/bag;
3. learns the model and the V-function from it (OUT/learn);
4. controls plant_sim with the policy node from the 16 initial states, over
   ROS in lockstep, with a recorder capturing the run (OUT/evaluate);
5. prints the result table beside the paper's figures.

Every node it started is stopped on exit or Ctrl-C; a node that dies stops
the demo with its name, its log and a non-zero exit.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

from symrl_common.processes import NodeDied
from symrl_learning.cli.collect import collect
from symrl_learning.cli.evaluate import evaluate
from symrl_learning.io.learn_config import load_config
from symrl_learning.pipeline.learn import learn
from symrl_learning.report.summary import learn_summary, results_table

ROOT = Path(__file__).resolve().parents[1]


def say(msg: str) -> None:
    print(f"\n== {msg}", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--paper", action="store_true", help="the paper's settings instead of the default preset")
    ap.add_argument("--preset", default="demo", help="a preset of config/learn_arm.yaml (default: demo)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the excitation and the learner")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", help="output directory (default runs/arm-<time>)")
    args = ap.parse_args(argv)
    out = Path(args.out or ROOT / "runs" / time.strftime("arm-%Y%m%d-%H%M%S")).resolve()
    if out.exists():
        print(f"demo: {out} exists; choose another --out", file=sys.stderr)
        return 2
    out.mkdir(parents=True)
    share = Path(get_package_share_directory("symrl_learning")) / "config"
    preset = None if args.paper else args.preset
    t0 = time.monotonic()
    try:
        say("1-2. collecting data: plant_sim (arm, lockstep) + excitation (paper protocol) + recorder")
        bag = collect(out, "arm", share / "protocol_arm.yaml", "arm_paper", args.seed)
        say(f"bag written: {bag}")
        say(f"3. learning ({'paper settings' if preset is None else 'preset ' + preset})")
        cfg = load_config(share / "learn_arm.yaml", preset)
        from dataclasses import replace

        summary = learn([bag], replace(cfg, seed=args.seed), out / "learn", args.jobs)
        say("4. controlling plant_sim with the policy node from the 16 initial states (ROS, lockstep)")
        results, _, eval_dir, plant = evaluate(out / "learn" / "policy.json", "arm", engine="ros",
                                               mode="lockstep", duration_s=10.0, out=out / "evaluate")
    except KeyboardInterrupt:
        print("\ndemo: interrupted; every node was stopped", file=sys.stderr)
        return 130
    except (NodeDied, TimeoutError) as err:
        print(f"\ndemo: error: {err}", file=sys.stderr)
        return 1
    say("5. results")
    print(learn_summary(summary))
    print("## Closed loop over ROS (plant_sim + policy node, lockstep), 10 s per start\n")
    print(results_table(results, plant))
    print(f"\nbag: {bag}\nartifacts: {out / 'learn'}/model.json, policy.json\n"
          f"learning report: {out / 'learn' / 'report'}/summary.md and *.png\n"
          f"closed-loop plots and bag: {eval_dir}/\n"
          f"total time {time.monotonic() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
