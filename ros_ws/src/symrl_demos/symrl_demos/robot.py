"""The whole story on a ros2_control robot, through joint_bridge: excitation, a bag, learn, control.

  source scripts/env.sh
  ros2 run symrl_demos robot                          # the fake ros2_control robot (the arm at 100 Hz)
  ros2 run symrl_demos robot --own-robot --bridge-params my_bridge.params.yaml   # your robot, already running
  ros2 run symrl_demos robot --preset tiny --free 2   # a quick check

1. joint_bridge from a params file (default: the shipped one, set for fake_robot), in front of
   fake_robot (unless --own-robot: then your robot's joint_state_broadcaster and controller);
2. 30 s of random excitation through the bridge (protocol_arm_robot.yaml: no reset, a robot cannot
   be teleported), recorded to OUT/bag;
3. learning with learn_arm_robot.yaml (--preset) into OUT/learn;
4. --free N free runs of the learnt policy through the bridge (evaluate --attach --free): before each,
   --rest-s seconds of the safe input let the arm come to rest where gravity holds it; a run counts when
   it reaches pi/4 within 5 s and stays within 0.1 rad;
5. OUT/report.md and results.json (with the bridge's last diagnostics).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

from symrl_common.processes import NodeGroup, executable
from symrl_demos import story
from symrl_learning.cli.evaluate import evaluate
from symrl_learning.core.criterion import Criterion
from symrl_learning.io.excitation_protocol import load_protocol
from symrl_learning.io.jsonfile import write_json_atomic
from symrl_learning.pipeline.evaluation import RosRun
from symrl_learning.report.summary import learn_summary
from symrl_plants.specs import ARM

REACH_S, TOLERANCE = 5.0, 0.1  # the paper's criterion (section III-B)


def excite(group: NodeGroup, protocol: Path, bag: Path, seed: int) -> None:
    planned = load_protocol(protocol, seed)
    rec = story.start_recorder(group, bag, "arm", planned.name)
    story.note("robot", f"2. {planned.total_steps * ARM.ts:.0f} s of excitation through the bridge ({protocol.name})")
    story.run_excitation(group, protocol, seed, timeout_s=planned.total_steps * ARM.ts + 120)
    group.stop(rec)


def main(argv=None) -> int:
    args = parse_args(argv)
    out = story.new_out(args.out, "robot", "robot")
    if out is None:
        return 2
    return story.guarded("robot", lambda: run(args, out))


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="robot", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--own-robot", action="store_true", help="do not start fake_robot: your robot is running")
    ap.add_argument("--bridge-params", help="joint_bridge's params file (default: the shipped one, for fake_robot)")
    ap.add_argument("--robot-arg", action="append", default=[], metavar="NAME:=VALUE",
                    help="a fake_robot parameter (repeatable), e.g. physics:=[m=0.066]")
    story.add_learn_args(ap, "learn_arm_robot.yaml")
    ap.add_argument("--free", type=int, default=16, help="free runs of the learnt policy")
    ap.add_argument("--rest-s", type=float, default=3.0, help="seconds of safe input before each free run")
    ap.add_argument("--duration", type=float, default=10.0, help="seconds per free run")
    ap.add_argument("--out", help="output directory (default runs/robot-<time>)")
    return ap


def parse_args(argv):
    ap = parser()
    args = ap.parse_args(argv)
    if args.free < 1 or args.rest_s < 0:
        ap.error("--free must be >= 1 and --rest-s >= 0")
    return args


def run(args, out: Path) -> int:
    """Steps 1-5 into ``out``."""
    config_dir = story.config_dir()
    bridge_params = Path(args.bridge_params or Path(get_package_share_directory("symrl_ros2_control")) / "config"
                         / "joint_bridge.params.yaml")
    t0 = time.monotonic()
    with NodeGroup(out / "logs") as group:
        if not args.own_robot:
            extra = [a for arg in args.robot_arg for a in ("-p", arg)]
            group.start("fake_robot", [executable("symrl_ros2_control", "fake_robot"), "--ros-args", *extra])
        story.note("robot", f"1. joint_bridge ({bridge_params})")
        group.start("joint_bridge", [executable("symrl_ros2_control", "joint_bridge"), "--ros-args",
                                     "--params-file", str(bridge_params)])
        excite(group, config_dir / "protocol_arm_robot.yaml", out / "bag", args.seed)
        story.note("robot", "3. learning")
        _, summary = story.learn_from([out / "bag"], config_dir / "learn_arm_robot.yaml",
                                      None if args.preset == "paper" else args.preset, args.seed, out / "learn",
                                      args.jobs)
        story.note("robot", f"4. {args.free} free runs through the bridge")
        criterion = Criterion(duration_s=args.duration, tolerance=TOLERANCE, reach_within_s=REACH_S)
        results = evaluate(out / "learn" / "policy.json", "arm", "ros", criterion, out=out / "evaluate",
                           ros=RosRun(mode="realtime", attach=True, free_runs=args.free, rest_s=args.rest_s)).results
    report(out, summary, results, t0)
    return 0


def report(out: Path, summary: dict, results, t0: float) -> None:
    """Step 5: OUT/report.md and results.json, the report printed."""
    runs = [r.to_dict() for r in results]
    reached = sum(r["reached"] for r in runs)
    text = "\n".join([learn_summary(summary), "## Free runs through joint_bridge", "",
                      f"{reached} of {len(runs)} free runs reach pi/4 within {REACH_S:g} s and stay "
                      f"within {TOLERANCE} rad (evaluate: {out / 'evaluate'}).", "",
                      f"Total time {time.monotonic() - t0:.0f} s. Bag {out / 'bag'}; artifacts {out / 'learn'}."])
    (out / "report.md").write_text(text + "\n", encoding="utf-8")
    write_json_atomic(out / "results.json", {"reached": reached, "free_runs": len(runs), "runs": runs,
                                             "learn": summary})
    print(text)


if __name__ == "__main__":
    sys.exit(main())
