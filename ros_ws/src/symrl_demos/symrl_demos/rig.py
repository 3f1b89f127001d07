"""The paper's pendulum experiment (section III-C) on a rig: the emulator, or a real port.

  source scripts/env.sh
  ros2 run symrl_demos rig                         # the device emulator (default)
  ros2 run symrl_demos rig --port /dev/ttyACM0     # a real rig (live control from rest only)
  ros2 run symrl_demos rig --preset tiny --control-s 3 --starts 2   # quick check
  ros2 run symrl_demos rig --online 3              # then learning while controlling, 3 batches
  ros2 run symrl_demos rig --task swingup          # the swing-up: [-3, 3] V to the upright (issue 15)

1. 30 s of random excitation among 11 levels over [-5, 5] V through the driver
   (realtime, no reset: hardware cannot be teleported), recorded to OUT/bag
   (--task swingup: protocol_pendulum_swingup.yaml, 55 s over [-3, 3] V);
2. learning with config/learn_pendulum.yaml (600 samples, 400 train / 200
   validation in the paper; --task swingup: learn_pendulum_swingup.yaml, to the
   upright) into OUT/learn;
2b. with --online N: the policy node (10 % exploration) and the online learner
   beside the driver for N batches of --batch-samples samples each, with no
   reset and no placed start (as on hardware: the policy's own motion only),
   relearning after each and swapping a candidate in when it passes the
   acceptance rule (OUT/online); the policy running at the end goes on to 3.
3. live closed-loop control with the policy node through the driver: from rest
   (alpha_0 = 0) and, on the emulator, from the placed starts alpha_0 = -pi and
   the 16 evenly spaced angles, each held at rest for HOLD_S and then let go (a
   run begins at the release); once with the discrete policy and once with the
   continuous refinement; a start counts when it reaches the reference within
   5 s (the swing-up: 10 s) and stays within 0.1 rad (wrapped: the upright is
   pi or -pi alike);
4. a report (OUT/report.md, results.json, plots like Fig. 8).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from symrl_common.processes import NodeDied, NodeGroup, executable, ros_args
from symrl_demos import story
from symrl_learning.core.criterion import Criterion
from symrl_learning.core.rollout import Rollout
from symrl_learning.io.excitation_protocol import load_protocol
from symrl_learning.io.jsonfile import write_json_atomic
from symrl_learning.io.policy_file import load_policy
from symrl_learning.pipeline.evaluation import judge
from symrl_learning.report.plots import plot_runs
from symrl_learning.report.summary import learn_summary, online_table
from symrl_learning.report.tables import markdown_table
from symrl_pendulum_driver.emulated_device import EmulatorParams, emulated_physics
from symrl_plants.specs import PENDULUM, make_plant

# --task: (learn config, excitation protocol), both in symrl_learning's config folder, and the seconds within
# which a live run must reach the reference (and stay within TOLERANCE): the paper's 5, the swing-up's 10 (the
# arm's learn_arm_swingup.yaml). The rig has no simulation model, so its configs have no physical_check.
TASKS = {"paper": ("learn_pendulum.yaml", "protocol_pendulum.yaml", 5.0),
         "swingup": ("learn_pendulum_swingup.yaml", "protocol_pendulum_swingup.yaml", 10.0)}
TOLERANCE = 0.1  # rad
# The emulator holds each placed start at rest this long before it lets go, as a hand on a rig would: the
# policy's window (its last two samples and input) then holds the start at rest, not the jump of the placing,
# and its first input acts as the release begins. Without the hold, the first two inputs after a placing
# were not the policy's answer to the start (the one it last sent, then one to a window across the jump).
HOLD_S = 0.5
DRIVER_FIGURES = ("latency_p50_ms", "latency_p99_ms", "latency_max_ms", "latency_samples", "frame_rate_hz",
                  "lost_frames", "crc_errors", "host_watchdog_trips", "device_watchdog_trips")


def wait_for(path: Path, group: NodeGroup, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        group.check()
        if time.monotonic() > deadline:
            raise TimeoutError(f"{path} did not appear within {timeout_s} s")
        time.sleep(0.1)


class Listener:
    """Measurements of the driver, and its latest diagnostics, in this process."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node
        from symrl_msgs.msg import Measurement

        rclpy.init()
        self.rclpy = rclpy
        self.node = Node("rig_listener")
        self.samples: list = []
        self.driver: dict = {}  # the driver's newest diagnostic values
        self.node.create_subscription(Measurement, "measurement", self.samples.append, 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 10)

    def on_diagnostics(self, msg) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if "latency_p99_ms" in values:
                self.driver = values

    def record(self, seconds: float, group: NodeGroup) -> list:
        self.samples.clear()
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            self.rclpy.spin_once(self.node, timeout_sec=0.02)
            group.check()
        return list(self.samples)

    def close(self):
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def run_of(samples) -> Rollout:
    """One live run (the samples a listener recorded) as a Rollout of one start."""
    y = np.array([m.y for m in samples])
    u = np.array([m.u_applied for m in samples[1:]])
    return Rollout(np.arange(len(y)) * PENDULUM.ts, y[None], u[None], None, np.zeros((1, len(u)), dtype=bool))


def control(group, listener, policy_path, starts, seconds, refine, side) -> list:
    """Live closed loop from each start; (alpha0, run) pairs."""
    node = group.start(f"policy{'_refine' if refine else ''}",
                       [executable("symrl_learning", "policy"),
                        *ros_args(policy=str(policy_path), plant="pendulum", refine=refine)])
    listener.record(2.0, group)  # the policy node comes up; the rig holds where it is
    out = []
    n = int(round(seconds / PENDULUM.ts)) + 1  # samples of a run: its start and one per step
    for i, alpha0 in enumerate(starts):
        if side is None:  # a real rig: from where it is
            samples = listener.record(seconds, group)
        else:  # held at rest at the start, then let go: the run begins at the release, the policy's window full
            release = side.place(alpha0, hold_s=HOLD_S)["release_step"]
            samples = [m for m in listener.record(HOLD_S + seconds + 0.5, group) if m.step >= release][:n]
        if len(samples) < 2:
            raise NodeDied("the driver published no measurements")
        out.append((alpha0, run_of(samples)))
        print(f"[rig] {'refined' if refine else 'discrete'}: start {i + 1}/{len(starts)} "
              f"(alpha_0 = {alpha0:.3f}) done", file=sys.stderr, flush=True)
    group.stop(node)
    return out


def online(group, policy_path: Path, bag: Path, config: Path, preset: str, out: Path, batches: int,
           batch_samples: int, seed: int) -> tuple[Path, list]:
    """Step 2b: learning while controlling the rig, no resets; (the policy running at the end, the history)."""
    learner = story.start_online_learner(
        group, config=str(config), preset="" if preset == "paper" else preset,
        policy=str(policy_path), base_bags=[str(bag)],
        out=str(out), batch_samples=batch_samples, max_batches=batches, seed=seed)
    policy = story.start_explorer(group, "policy_online", policy_path, "pendulum")
    # Every batch takes batch_samples x Ts of the rig, and a relearn after it; the last relearn ends the learner.
    rc = group.wait(learner, timeout_s=batches * (batch_samples * PENDULUM.ts + 300) + 60)
    group.stop(policy)
    if rc != 0:
        raise NodeDied(f"the online learner failed with status {rc}:\n{group.tail(learner)}")
    history, current = story.online_outcome(out, policy_path)
    for h in history:
        story.note("rig", f"online: batches 1-{h['batch']}, {h['samples']} samples: {h['decision']}")
    return current, history


def rows(loaded, runs, tolerance, reach_s):
    res = []
    for alpha0, run in runs:
        r = judge(PENDULUM, loaded.policy, [[alpha0, 0.0]], run, Criterion(tolerance=tolerance, reach_within_s=reach_s))[0]
        res.append({"alpha0": alpha0, "alpha_first": float(run.y[0, 0, 0]), "settle_time": r.settle_time,
                    "steady_state_error": r.steady_state_error, "cumulative_reward": r.cumulative_reward,
                    "reached": r.reached})
    return res


def table(title, res, reference, reach_s: float, paper: bool) -> str:
    body = markdown_table(
        ["alpha_0", "reach & stay [s]", "steady-state error [rad]", "cumulative reward", "ok"],
        [[f"{r['alpha0']:.3f}", "never" if r["settle_time"] is None else f"{r['settle_time']:.2f}",
          f"{r['steady_state_error']:.3f}", f"{r['cumulative_reward']:.4g}", "yes" if r["reached"] else "NO"]
         for r in res])
    ok = sum(r["reached"] for r in res)
    sse = np.median([r["steady_state_error"] for r in res])
    return "\n".join([f"### {title}", "", body, "",
                      f"{ok} of {len(res)} starts reach {reference:.4g} rad within {reach_s:g} s; median steady-state "
                      f"error {sse:.3f} rad" + (" (paper, real rig: 0.1 rad with the discrete policy)" if paper else ""),
                      ""])


def optimum_line(cfg, res, seconds: float) -> str:
    """The live runs' mean return beside the optimum of the emulator's pendulum from the same starts: dynamic
    programming on its true state (core/optimal.py), the same actions and reward. The rig's sample of actuation
    delay costs that optimum nothing from a held start: the input that acts first after the release was sent
    while the link was held at the start, and each later one a sample before it acts, when the (noise-free)
    state it acts on follows from the last sample and the input pending. So this is the task's optimum; only
    the emulator's angle noise (0.001 rad) is left out of it."""
    plant = make_plant("arm", **emulated_physics(EmulatorParams()))
    mean = float(np.mean([r["cumulative_reward"] for r in res]))
    return story.optimum_line(plant, cfg, [[r["alpha0"], 0.0] for r in res], int(round(seconds / PENDULUM.ts)),
                              mean, "the emulator's pendulum")


@dataclass
class Live:
    """What the live part of the story (steps 1-3, through the driver) gives the report."""

    cfg: object
    summary: dict
    policy_path: Path
    history: list
    loaded: object
    discrete: list
    refined: list
    driver: dict
    emulated: bool


def main(argv=None) -> int:
    args = parse_args(argv)
    out = story.new_out(args.out, "pendulum", "rig")
    if out is None:
        return 2
    return story.guarded("rig", lambda: run(args, out))


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="rig", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--port", help="a real rig's serial port; default: start the emulator")
    ap.add_argument("--task", choices=sorted(TASKS), default="paper",
                    help="paper: to pi/4 over [-5, 5] V (default); swingup: [-3, 3] V to the upright")
    story.add_learn_args(ap, "the task's learn config")
    ap.add_argument("--control-s", type=float, default=10.0, help="seconds of live control per start")
    ap.add_argument("--online", type=int, default=0, metavar="N",
                    help="then N batches of learning while controlling, before the live runs (step 2b)")
    ap.add_argument("--batch-samples", type=int, default=200, help="--online: samples per batch (200: 10 s)")
    ap.add_argument("--starts", type=int, default=18, help="how many of the starts to run (emulator)")
    ap.add_argument("--emulator-arg", action="append", default=[], help="extra emulator argument (repeatable)")
    ap.add_argument("--out", help="output directory (default runs/pendulum-<time>)")
    return ap


def parse_args(argv):
    ap = parser()
    args = ap.parse_args(argv)
    if args.online < 0 or args.batch_samples < 10:
        ap.error("--online must be >= 0 and --batch-samples >= 10")
    return args


def run(args, out: Path) -> int:
    """Steps 1-4 into ``out``."""
    share = story.config_dir()
    config, protocol = (share / name for name in TASKS[args.task][:2])
    reach_s = TASKS[args.task][2]
    planned = load_protocol(protocol)
    t0 = time.monotonic()
    live = live_story(args, out, config, protocol, planned)
    report(args, out, live, reach_s, t0)
    return 0


def live_story(args, out: Path, config: Path, protocol: Path, planned) -> Live:
    """Steps 1-3 through the driver: excitation, learning (and 2b, online), live control; every node stopped."""
    side = listener = None
    try:
        with NodeGroup(out / "logs") as group:
            port, side = connect(group, args, out)
            bag = excite(group, out, port, protocol, planned, args.seed)
            story.note("rig", "2. learning")
            cfg, summary = story.learn_from([bag], config, None if args.preset == "paper" else args.preset,
                                            args.seed, out / "learn", args.jobs)
            policy_path, history = out / "learn" / "policy.json", []
            if args.online:
                story.note("rig", f"2b. {args.online} batches of learning while controlling")
                policy_path, history = online(group, policy_path, bag, config, args.preset, out / "online",
                                              args.online, args.batch_samples, args.seed)
            loaded = load_policy(policy_path)
            starts = ([0.0] if side is None else [s[0] for s in PENDULUM.starts])[: max(1, args.starts)]
            story.note("rig", "3. live control through the driver")
            listener = Listener()
            discrete = control(group, listener, policy_path, starts, args.control_s, False, side)
            refined = control(group, listener, policy_path, starts, args.control_s, True, side)
    finally:
        if listener is not None:
            listener.close()
        if side is not None:
            side.close()
    return Live(cfg, summary, policy_path, history, loaded, discrete, refined,
                {k: listener.driver.get(k) for k in DRIVER_FIGURES}, side is not None)


def connect(group, args, out: Path):
    """(the port the driver opens, the emulator's side channel or None): --port, or an emulator started here."""
    if args.port is not None:
        return args.port, None
    from symrl_pendulum_driver.side_channel import SideChannel

    link, sock = out / "pendulum.tty", out / "pendulum.sock"
    group.start("emulator", [executable("symrl_pendulum_driver", "emulator"), "--link", str(link),
                             "--side-channel", str(sock), "--seed", str(args.seed), *args.emulator_arg])
    wait_for(link, group)
    wait_for(sock, group)
    return str(link), SideChannel(str(sock))


def excite(group, out: Path, port: str, protocol: Path, planned, seed: int) -> Path:
    """Step 1: the recorder and the driver, then the protocol through it (realtime, no reset); the bag."""
    bag = out / "bag"
    rec = story.start_recorder(group, bag, "pendulum", planned.name)
    group.start("driver", [executable("symrl_pendulum_driver", "driver"), *ros_args(port=port)])
    seconds = planned.total_steps * PENDULUM.ts
    story.note("rig", f"1. {seconds:.0f} s of excitation through the driver ({protocol.name})")
    story.run_excitation(group, protocol, seed, timeout_s=180)
    group.stop(rec)
    return bag


def report(args, out: Path, live: Live, reach_s: float, t0: float) -> None:
    """Step 4: the tables, the swing-up's optimum, Fig. 8's plots, OUT/report.md and results.json."""
    res_d = rows(live.loaded, live.discrete, TOLERANCE, reach_s)
    res_r = rows(live.loaded, live.refined, TOLERANCE, reach_s)
    reference = live.loaded.policy.reward.spec.reference
    optimum = optimum_lines(args, live, res_d, res_r)
    plot_fig8(args, out, live, reference)
    online_part = ["### Learning while controlling (no resets)", "", online_table(live.history), ""] \
        if live.history else []
    text = "\n".join([learn_summary(live.summary), *online_part,
                      f"## Live control through the driver ({live.policy_path})", "",
                      *(table(title, res, reference, reach_s, args.task == "paper")
                        for title, res in (("Discrete policy", res_d), ("Continuous refinement", res_r))),
                      *optimum,
                      "### Driver (its last diagnostics)", "",
                      ", ".join(f"{k} {v}" for k, v in live.driver.items()), "",
                      f"Total time {time.monotonic() - t0:.0f} s. Bag {out / 'bag'}; artifacts {out / 'learn'}; "
                      f"plots {out}/fig8_*.png."])
    (out / "report.md").write_text(text + "\n", encoding="utf-8")
    write_json_atomic(out / "results.json", {"discrete": res_d, "refined": res_r, "learn": live.summary,
                                             "policy": str(live.policy_path), "online": live.history,
                                             "device": "emulator" if live.emulated else args.port,
                                             "driver": live.driver})
    print(text)


def optimum_lines(args, live: Live, res_d, res_r) -> list[str]:
    """--task swingup on the emulator's own physics: each mode's mean return beside the optimum (and a blank)."""
    if not (args.task == "swingup" and live.emulated and not args.emulator_arg):
        return []
    lines = [f"{label}: {optimum_line(live.cfg, res, args.control_s)}" for label, res in
             (("discrete", res_d), ("refined", res_r))]
    for line in lines:
        story.note("rig", line)
    return lines + [""]


def plot_fig8(args, out: Path, live: Live, reference: float) -> None:
    """OUT/fig8_<mode>.png: the runs from 0 and -pi (or the first), as Fig. 8."""
    for label, runs in (("discrete", live.discrete), ("refined", live.refined)):
        pick = [r for r in runs if r[0] in (0.0, -math.pi)] or runs[:1]
        plot_runs(out / f"fig8_{label}.png", [(f"alpha0={a:.2f}", r.t, r.y[0], r.u[0]) for a, r in pick], ["alpha"],
                  reference, title=f"pendulum rig ({'emulator' if live.emulated else args.port}), {label} policy",
                  u_label="u [V]")


if __name__ == "__main__":
    sys.exit(main())
