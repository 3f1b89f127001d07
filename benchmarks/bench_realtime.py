#!/usr/bin/env python3
"""Real-time figures of the policy node (issue 5), printed beside their targets.

1. compute: the per-step decision (window -> argmax over U) of each policy
   file given, timed in-process over a closed-loop run: p50 / p99 (target p99
   below 1 ms);
2. ROS loop: plant_sim (realtime, Ts 0.05 s) and the policy node as processes
   for --seconds; measurement-to-command latency read off the header stamps
   (plant publish -> policy publish, one clock), p50 / p99 / max, and deadline
   misses (a step whose command came later than Ts, or never), counted from
   the first command the listener sees (discovery); once on an idle
   machine and once with the other cores loaded by busy processes.

  source scripts/env.sh
  python benchmarks/bench_realtime.py --arm runs/arm/learn/policy.json \\
      [--hopper runs/hopper/policy.json] [--seconds 120] [--online-bag runs/arm/bag]
  python benchmarks/bench_realtime.py --preset tiny    # a smoke run: 3 s a pass, 300 decisions timed, the
                                                       # arm policy kept in symrl_learning's test data

--online-bag adds a third pass: the online learner beside the loop, relearning
batch after batch (issue: learning while controlling; target the same).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time

import common
import numpy as np

from symrl_common.processes import NodeGroup, executable, ros_args
from symrl_learning.core.policy import decide
from symrl_learning.core.window import RegressorWindow
from symrl_learning.io.policy_file import load_policy
from symrl_plants.specs import ARM, spec_of

# --preset tiny's arm policy: one kept from a real demo run (symrl_learning's test data; its README says which).
TINY_POLICY = common.ROOT / "ros_ws" / "src" / "symrl_learning" / "test" / "data" / "limit_cycle" / "current.json"


def compute_times(path: str, n_steps: int) -> np.ndarray:
    loaded = load_policy(path)
    spec = spec_of(loaded.plant)
    if spec is None or spec.model is None:
        raise SystemExit(f"bench_realtime: {path} is for {loaded.plant!r}, which has no simulation model to time it on")
    plant = spec.simulator()
    window = RegressorWindow.for_policy(loaded.policy)
    x = np.array(spec.starts[-1], dtype=float)  # arm: from pi; hopper: from a ground contact
    u, times = 0.0, []
    for k in range(n_steps):
        window.push(k, plant.output(x), u)
        t0 = time.perf_counter()
        d = decide(loaded.policy, window)
        times.append(time.perf_counter() - t0)
        u = plant.saturate(d.u[0])
        x = plant.step(x, u)
    warmup = max(loaded.layout.ny, loaded.layout.nu) - 1 + loaded.policy.input_delay
    return np.array(times[warmup:])  # timed decisions only, not the safe first ones


def busy(stop):
    while not stop.is_set():
        pass


def ros_loop(policy: str, seconds: float, loaded_cores: int, online: list | None = None):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from symrl_msgs.msg import Command, Measurement

    stop = mp.Event()
    burners = [mp.Process(target=busy, args=(stop,), daemon=True) for _ in range(loaded_cores)]
    for b in burners:
        b.start()
    meas, cmds, diag = {}, {}, {}
    try:
        with NodeGroup() as group:
            group.start("policy", [executable("symrl_learning", "policy"), *ros_args(policy=policy)])
            group.start("plant_sim", [executable("symrl_plants", "plant_sim"), *ros_args(plant="arm", mode="realtime")])
            if online:
                group.start("online", online)
            rclpy.init()
            node = Node("bench_realtime")

            def stamp(m):
                return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9

            node.create_subscription(Measurement, "measurement", lambda m: meas.setdefault(m.step, stamp(m)), 100)
            node.create_subscription(Command, "command", lambda c: cmds.setdefault(c.step, stamp(c)), 100)

            def on_diag(msg):  # the policy node's own counts: what it answered, what it missed
                for st in msg.status:
                    if st.name.endswith(": policy"):
                        diag.update({kv.key: kv.value for kv in st.values})

            node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
            t_end = time.monotonic() + seconds + 2.0
            while time.monotonic() < t_end:
                rclpy.spin_once(node, timeout_sec=0.05)
                group.check()
            node.destroy_node()
            rclpy.try_shutdown()
    finally:
        stop.set()
        for b in burners:
            b.join(timeout=2)
    # From the first step whose command this listener saw: its subscription to
    # the policy's commands matches later than the one to the plant's
    # measurements (about 3 s here), and before that every step would count
    # as a miss of the listener's, not of the loop's. Skip the cut-off end too.
    first = min(cmds) if cmds else max(meas, default=0) + 1
    steps = [s for s in sorted(meas)[:-2] if s >= first]
    ts = ARM.ts
    lat = np.array([cmds[s] - meas[s] for s in steps if s in cmds])
    missing = sum(1 for s in steps if s not in cmds)
    late = int(np.count_nonzero(lat > ts))
    return lat, missing + late, len(steps), missing, diag


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_preset(ap)
    ap.add_argument("--arm", help="an arm policy.json (required but with --preset tiny: TINY_POLICY)")
    ap.add_argument("--hopper", help="a hopper policy.json")
    ap.add_argument("--cartpole", help="a cart-pole policy.json (compute only)")
    ap.add_argument("--seconds", type=float, help="duration of each ROS run (default 120; --preset tiny: 3)")
    ap.add_argument("--steps", type=int, help="decisions timed per policy (default 3000; --preset tiny: 300)")
    ap.add_argument("--online-bag", help="a third pass: the online learner relearns beside the loop from this "
                                         "base bag (the --arm policy's), batches of --online-batch samples")
    ap.add_argument("--online-batch", type=int, default=200)
    ap.add_argument("--online-out", default="/tmp/bench_realtime_online")
    args = common.sized(ap.parse_args(), {"seconds": 120.0, "steps": 3000}, {"seconds": 3.0, "steps": 300})
    if args.arm is None:
        if args.preset != common.TINY:
            ap.error("--arm is required")
        args.arm = str(TINY_POLICY)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    common.print_machine()

    print("policy compute per step (in-process, decide()):")
    for name, path in (("arm", args.arm), ("hopper", args.hopper), ("cartpole", args.cartpole)):
        if path:
            s = common.spread(compute_times(path, args.steps) * 1e3)
            p50, p99 = s["p50_ms"], s["p99_ms"]
            print(f"  {name:8s} p50 {p50:.3f} ms  p99 {p99:.3f} ms  max {s['max_ms']:.3f} ms  "
                  f"(target p99 < 1 ms: {'met' if p99 < 1 else 'NOT met'})")
    cores = max(1, (os.cpu_count() or 2) - 1)
    passes = [("idle", 0, None), (f"{cores} other core(s) loaded", cores, None)]
    if args.online_bag:
        from ament_index_python.packages import get_package_share_directory

        out = f"{args.online_out}-{os.getpid()}"
        config = os.path.join(get_package_share_directory("symrl_learning"), "config", "learn_arm.yaml")
        passes.append((f"online learner relearning (batches of {args.online_batch}, nice +10, 1 job; history in {out})",
                       0, [executable("symrl_learning", "online"),
                           *ros_args(config=config, policy=args.arm, base_bags=[args.online_bag], out=out,
                                     batch_samples=args.online_batch)]))
    for label, load, online in passes:
        lat, misses, n, missing, diag = ros_loop(args.arm, args.seconds, load, online)
        s = common.spread(lat * 1e3)
        p50, p99 = s["p50_ms"], s["p99_ms"]
        print(f"ROS realtime loop, arm Ts {ARM.ts} s, {args.seconds:.0f} s, {label}: {n} steps, latency "
              f"p50 {p50:.2f} ms p99 {p99:.2f} ms max {s['max_ms']:.2f} ms, deadline misses {misses} "
              f"(target p99 < 5 ms, no misses: {'met' if p99 < 5 and misses == 0 else 'NOT met'})")
        if online:
            hist = os.path.join(out, "online.jsonl")
            done = open(hist).read().splitlines() if os.path.exists(hist) else []
            print(f"  relearns finished during the pass: {len(done)} (target: at least 3 batches)")
        print(f"  of which no command seen: {missing}; the policy node's own count: {diag.get('steps')} steps "
              f"answered, {diag.get('deadline_misses')} over Ts, compute p99 {diag.get('compute_p99_ms')} ms, "
              f"window breaks {diag.get('window_breaks')}, safe inputs {diag.get('safe_inputs')}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
