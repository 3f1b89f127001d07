"""The whole story on the simulated arm: collect -> record -> learn -> control.

  scripts/demo.sh                   the default preset (about 10 min on 2 cores)
  scripts/demo.sh --paper           the paper's settings (Tables I and II)
  scripts/demo.sh --preset tiny     plumbing only (seconds of learning)
  scripts/demo.sh --online [--from DIR]
                                    then learning while controlling an arm with 20 % more
                                    mass, from the nominal policy (this run's, or DIR's)
  scripts/demo.sh --online --from-nothing
                                    learning while controlling the heavier arm from nothing:
                                    a short excitation on it (396 samples), a first policy, the loop
  scripts/demo.sh --online --rig    the same on the emulated pendulum rig, with no resets, as on
                                    hardware: rig --online 3 (excitation, a first policy,
                                    three batches beside the driver, then the live runs)
  scripts/demo.sh --task swingup    the swing-up instead: [-3, 3] V, too weak to lift the arm
                                    straight up, to the upright (learn_arm_swingup.yaml), with
                                    the optimum of the task (dynamic programming) beside it

1. starts plant_sim (arm, lockstep), the excitation node with the paper's arm
   protocol and a recorder, as processes; waits for the protocol to finish;
2. the bag is in OUT/bag;
3. learns the model and the V-function from it (OUT/learn);
4. controls plant_sim with the policy node from the 16 initial states, over
   ROS in lockstep, with a recorder capturing the run (OUT/evaluate);
5. prints the result table beside the paper's figures (--task swingup: beside the
   optimal return, from dynamic programming on the arm's true state, core/optimal.py);
6. with --online: plant_sim (realtime, m +20 %, reset to a paper start every
   5 s) under the nominal policy with 10 % exploration, and the online learner
   beside them (OUT/online): per batch, samples so far, held-out one-step
   error, candidate reward, swapped or not, and the candidate's starts
   reached on the changed plant; then the last accepted policy from the 16
   starts on the changed plant. With --from-nothing, steps 1-5 are replaced by
   the short protocol (protocol_arm_short.yaml) on the changed arm over ROS and
   a first policy learnt from it at the small preset: the loop starts from that.

Every node it started is stopped on exit or Ctrl-C; a node that dies stops
the demo with its name, its log and a non-zero exit.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

from symrl_common.processes import NodeGroup, executable, ros_args
from symrl_demos import story
from symrl_demos.story import say
from symrl_learning.cli.evaluate import evaluate
from symrl_learning.core.criterion import Criterion
from symrl_learning.core.window import RegressorWindow
from symrl_learning.pipeline.collect import collect
from symrl_learning.report.summary import learn_summary, online_table, results_table
from symrl_plants.specs import ARM, make_plant

# task: (protocol, learn config, protocol name)
TASKS = {"paper": ("protocol_arm.yaml", "learn_arm.yaml", "arm_paper"),
         "swingup": ("protocol_arm_swingup.yaml", "learn_arm_swingup.yaml", "arm_swingup")}
HEAVIER = "m=0.066"  # the arm's mass 0.055 kg, +20 %
BATCH, BATCHES = 101, 6  # a batch: one 5 s episode; 606 closed-loop samples in all


def main(argv=None) -> int:
    ap, args = parse_args(argv)
    if args.rig:
        return run_rig(args)
    out = story.new_out(args.out, "arm", "demo")
    if out is None:
        return 2
    share = story.config_dir()
    t0 = time.monotonic()
    if args.earlier or args.from_nothing:
        return story.guarded("demo", lambda: online_only(args, out, share, t0), lead="\n")
    return story.guarded("demo", lambda: nominal_then_online(args, out, share, t0), lead="\n")


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="demo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", choices=sorted(TASKS), default="paper",
                    help="paper: the arm to pi/4 (default); swingup: [-3, 3] V to the upright")
    ap.add_argument("--paper", action="store_true", help="the paper's settings instead of the default preset")
    ap.add_argument("--preset", default="demo", help="a preset of the task's learn config (default: demo)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the excitation and the learner")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", help="output directory (default runs/arm-<time>)")
    ap.add_argument("--online", action="store_true", help="then learning while controlling a heavier arm (step 6)")
    ap.add_argument("--from", dest="earlier", help="--online only: the nominal policy and bag of an earlier demo's OUT")
    ap.add_argument("--from-nothing", action="store_true",
                    help="--online only: start from a short excitation of the changed arm, not a nominal policy")
    ap.add_argument("--physics", help=f"--online: the changed plant (default {HEAVIER})")
    ap.add_argument("--rig", action="store_true", help="--online only: on the emulated pendulum rig (symrl_demos rig)")
    return ap


def parse_args(argv):
    """(the parser, the arguments checked: what excludes what)."""
    ap = parser()
    args = ap.parse_args(argv)
    if args.rig:
        if not args.online or args.earlier or args.from_nothing or args.physics or args.task != "paper":
            ap.error("--rig goes with --online alone (and --preset, --paper, --seed, --jobs, --out)")
        return ap, args
    args.physics = args.physics or HEAVIER
    if (args.earlier or args.from_nothing) and not args.online:
        ap.error("--from and --from-nothing need --online")
    if args.earlier and args.from_nothing:
        ap.error("--from and --from-nothing exclude each other")
    if args.online and args.task != "paper":
        ap.error("--online is the paper task's (the nominal arm to pi/4, then a heavier arm)")
    return ap, args


def run_rig(args) -> int:
    """--online --rig: the rig story on the emulator, with three batches of learning while controlling."""
    return subprocess.call([executable("symrl_demos", "rig"), "--online", "3",
                            "--preset", "paper" if args.paper else args.preset, "--seed", str(args.seed),
                            "--jobs", str(args.jobs), *(["--out", args.out] if args.out else [])])


def online_only(args, out: Path, share: Path, t0: float) -> int:
    """--online --from DIR / --from-nothing: step 6 alone, from an earlier demo's policy or a first one."""
    if args.from_nothing:
        policy, bag = first_policy(out, share, args.physics, args.seed, args.jobs)
    else:
        earlier = Path(args.earlier).resolve()
        policy, bag = earlier / "learn" / "policy.json", earlier / "bag"
    start = "a first policy from the short protocol" if args.from_nothing else "the nominal policy"
    return online(out, policy, bag, share, args.physics, t0, start)


def nominal_then_online(args, out: Path, share: Path, t0: float) -> int:
    """Steps 1-5 on the nominal arm, then (--online) step 6 from the policy learnt."""
    bag, cfg, summary, (results, eval_dir, plant) = nominal_story(args, out, share)
    print_results(args, out, bag, cfg, summary, results, eval_dir, plant, t0)
    if args.online:
        return online(out, out / "learn" / "policy.json", bag, share, args.physics, t0)
    return 0


def nominal_story(args, out: Path, share: Path):
    """Steps 1-4: collect, learn, control over ROS; (bag, config, learn summary, (results, eval dir, plant))."""
    protocol, config, protocol_name = TASKS[args.task]
    preset = None if args.paper else args.preset
    say(f"1-2. collecting data: plant_sim (arm, lockstep) + excitation ({protocol}) + recorder")
    bag = collect(out, "arm", share / protocol, protocol_name, args.seed)
    say(f"bag written: {bag}")
    say(f"3. learning ({'paper settings' if preset is None else 'preset ' + preset})")
    cfg, summary = story.learn_from([bag], share / config, preset, args.seed, out / "learn", args.jobs)
    say("4. controlling plant_sim with the policy node from the 16 initial states (ROS, lockstep)")
    done = evaluate(out / "learn" / "policy.json", "arm", "ros", replace(cfg.criterion, duration_s=10.0),
                    out=out / "evaluate")
    return bag, cfg, summary, (done.results, done.out, done.plant)


def print_results(args, out: Path, bag: Path, cfg, summary, results, eval_dir, plant, t0: float) -> None:
    """Step 5: the learning summary, the closed loop's table (and the swing-up's optimum), where things are."""
    say("5. results")
    print(learn_summary(summary))
    print("## Closed loop over ROS (plant_sim + policy node, lockstep), 10 s per start\n")
    print(results_table(results, plant, paper_task=args.task == "paper"))
    if args.task == "swingup":
        print(optimum_line(cfg, results))
    print(f"\nbag: {bag}\nartifacts: {out / 'learn'}/model.json, policy.json\n"
          f"learning report: {out / 'learn' / 'report'}/summary.md and *.png\n"
          f"closed-loop plots and bag: {eval_dir}/\n"
          f"total time {time.monotonic() - t0:.0f} s")


def optimum_line(cfg, results) -> str:
    """The policy's mean return beside the task's optimum (DP on the arm's true state, same starts, and the
    controller's first inputs safe where it waits for its window: core/optimal.py)."""
    wait = RegressorWindow.warmup(cfg.layout, cfg.input_delay, cfg.criterion.start_at_rest)
    mean = sum(r.cumulative_reward for r in results) / len(results)
    return "\n" + story.optimum_line(make_plant("arm"), cfg, [r.initial_state for r in results],
                                     int(round(10.0 / ARM.ts)), mean,
                                     "the arm's true state, the same actions and reward", wait)


def first_policy(out: Path, share: Path, physics: str, seed: int, jobs: int) -> tuple[Path, Path]:
    """--from-nothing: the short protocol on the changed arm over ROS (lockstep), and a first policy from it."""
    say(f"1-3. from nothing: the short protocol on the arm with {physics} (plant_sim, lockstep), then learning "
        "at the small preset")
    bag = collect(out, "arm", share / "protocol_arm_short.yaml", "arm_short", seed, physics=[physics])
    _, summary = story.learn_from([bag], share / "learn_arm.yaml", "small", seed, out / "learn", jobs)
    say(f"   {summary['data']['rows']} rows learnt from; the first policy: {out / 'learn' / 'policy.json'}")
    return out / "learn" / "policy.json", bag


def online(out: Path, policy: Path, bag: Path, share: Path, physics: str, t0: float,
           start: str = "the nominal policy") -> int:
    """Step 6: learning while controlling the changed arm, from ``start`` (the policy file ``policy``)."""
    if not policy.exists() or not bag.exists():
        print(f"demo: --online needs a nominal policy and its bag: {policy}, {bag}", file=sys.stderr)
        return 2
    say(f"6. learning while controlling: the arm with {physics} (realtime), from {policy}")
    before = evaluate(policy, "arm", "pure", Criterion(duration_s=10.0), physics=[physics],
                      out=out / "online_nominal_on_changed").results
    say(f"   the starting policy on the changed arm: {sum(r.reached for r in before)} of 16 starts")
    if not learn_while_controlling(out, policy, bag, share, physics):
        return 1
    history, current = story.online_outcome(out / "online", policy)
    print(f"\n## Learning while controlling: arm with {physics}, from {start}\n")
    print(online_table(history, on_plant="candidate on the changed arm"))
    results = evaluate(current, "arm", "pure", Criterion(duration_s=10.0), physics=[physics],
                       out=out / "online" / "evaluate").results
    print(f"\nThe policy running at the end ({current.name}) on the changed arm:\n")
    print(results_table(results, "arm"))
    print(f"\nonline history: {out / 'online' / 'online.jsonl'}; candidates: {out / 'online' / 'policies'}/\n"
          f"total time {time.monotonic() - t0:.0f} s")
    return 0


def learn_while_controlling(out: Path, policy: Path, bag: Path, share: Path, physics: str) -> bool:
    """The online learner, the policy node (10 % exploration) and plant_sim (realtime, the changed arm) until
    the learner's last batch; False (and its log) when the learner failed."""
    starts = [json_state(s) for s in ARM.starts]
    with NodeGroup(out / "online_logs") as group:
        learner = story.start_online_learner(
            group, config=str(share / "learn_arm.yaml"), preset="small", policy=str(policy), base_bags=[str(bag)],
            out=str(out / "online"), batch_samples=BATCH, max_batches=BATCHES, episode_samples=BATCH,
            starts=starts, judge_physics=[physics])
        story.start_explorer(group, "policy", policy, "arm")
        group.start("plant_sim", [executable("symrl_plants", "plant_sim"),
                                  *ros_args(plant="arm", mode="realtime", physics=[physics])])
        if group.wait(learner, timeout_s=900) != 0:
            print(f"demo: the online learner failed:\n{group.tail(learner)}", file=sys.stderr)
            return False
    return True


def json_state(state) -> str:
    return json.dumps([float(v) for v in state])


if __name__ == "__main__":
    sys.exit(main())
