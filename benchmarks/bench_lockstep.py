#!/usr/bin/env python3
"""Lockstep throughput over ROS: simulated steps per second of plant_sim.

Starts the installed plant_sim (lockstep) and a controller as separate
processes (the excitation node with a random-every-step protocol, or the
policy node on a given policy.json), and reports steps/s from the step
numbers of the measurements it samples in this process. It samples (the
newest measurement every 20 ms, best effort) rather than taking every one:
on 2 cores a listener taking all of them used 0.3-0.4 ms of CPU per step,
a third of the budget of the two nodes it measures.

  source scripts/env.sh
  python benchmarks/bench_lockstep.py --plant hopper --steps 5000
  python benchmarks/bench_lockstep.py --plant hopper --policy out/hopper/policy.json
  python benchmarks/bench_lockstep.py --preset tiny      # a smoke run: 500 steps
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import common
import rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from symrl_msgs.msg import Measurement

from symrl_common.processes import executable as exe
from symrl_plants.specs import spec_of


class Counter(Node):
    def __init__(self):
        super().__init__("bench_counter")
        self.first = self.last = None  # (step, perf_counter time it was taken)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(Measurement, "measurement", self.on_meas, qos)

    def on_meas(self, msg):
        seen = (msg.step, time.perf_counter())
        if self.first is None:
            self.first = seen
        self.last = seen

    @property
    def steps(self) -> int:
        return 0 if self.first is None else self.last[0] - self.first[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plant", default="hopper", choices=["arm", "hopper"])
    common.add_preset(ap)
    ap.add_argument("--steps", type=int, help="steps measured (default 5000; --preset tiny: 500)")
    ap.add_argument("--policy", help="policy.json: use the policy node as the controller")
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "77")))
    args = common.sized(ap.parse_args(), {"steps": 5000}, {"steps": 500})
    common.print_machine()

    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(env)
    plant = spec_of(args.plant)
    sim = [exe("symrl_plants", "plant_sim"), "--ros-args", "-p", f"plant:={args.plant}",
           "-p", "mode:=lockstep", "-p", "wait_for_subscribers:=2"]
    with tempfile.TemporaryDirectory() as tmp:
        if args.policy:
            ctl = [exe("symrl_learning", "policy"), "--ros-args", "-p", f"policy:={args.policy}"]
        else:
            proto = Path(tmp, "bench.yaml")
            proto.write_text(
                f"format: symrl.protocol/1\nname: bench\nplant: {args.plant}\n"
                f"segments: [{{type: random_every_step, steps: {args.steps}, reset: none}}]\n"
            )
            ctl = [exe("symrl_learning", "excitation"), "--ros-args", "-p", f"protocol:={proto}"]
        rclpy.init()
        counter = Counter()
        procs = [subprocess.Popen(sim, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
                 subprocess.Popen(ctl, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
        try:
            deadline = time.monotonic() + 120
            while counter.steps < args.steps and time.monotonic() < deadline:
                rclpy.spin_once(counter, timeout_sec=0.1)
                time.sleep(0.02)
        finally:
            for p in procs:
                if p.poll() is None:
                    p.send_signal(signal.SIGINT)
            for p in procs:
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
            counter.destroy_node()
            rclpy.try_shutdown()
    if counter.steps < 1:
        sys.exit("no measurements received")
    rate = counter.steps / (counter.last[1] - counter.first[1])
    controller = "policy node" if args.policy else "excitation node"
    print(f"{args.plant} lockstep over ROS with the {controller}: {counter.steps} steps, "
          f"{rate:.0f} steps/s ({rate * plant.ts:.2f}x real time at Ts {plant.ts} s); target >= 1000 steps/s")


if __name__ == "__main__":
    main()
