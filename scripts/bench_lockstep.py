#!/usr/bin/env python3
"""Lockstep throughput over ROS: simulated steps per second of plant_sim.

Starts the installed plant_sim (lockstep) and a controller as separate
processes (the excitation node with a random-every-step protocol, or the
policy node on a given policy.json), listens to the measurements in this
process, and reports steps/s between the first and the last measurement.

  source scripts/env.sh
  python scripts/bench_lockstep.py --plant hopper --steps 5000
  python scripts/bench_lockstep.py --plant hopper --policy out/hopper/policy.json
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

import rclpy
from rclpy.node import Node
from symrl_msgs.msg import Measurement

from symrl_plants.dynamics import make_plant

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / "ros_ws" / "install"


def exe(pkg: str, name: str) -> str:
    path = INSTALL / pkg / "lib" / pkg / name
    if not os.access(path, os.X_OK):
        sys.exit(f"{path} is not installed; run scripts/setup.sh")
    return str(path)


class Counter(Node):
    def __init__(self):
        super().__init__("bench_counter")
        self.n = 0
        self.first = self.last = None
        self.create_subscription(Measurement, "measurement", self.on_meas, 1000)

    def on_meas(self, msg):
        now = time.perf_counter()
        if self.first is None:
            self.first = now
        self.last = now
        self.n += 1


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plant", default="hopper", choices=["arm", "hopper"])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--policy", help="policy.json: use the policy node as the controller")
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "77")))
    args = ap.parse_args()

    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(env)
    plant = make_plant(args.plant)
    sim = [exe("symrl_plants", "plant_sim"), "--ros-args", "-p", f"plant:={args.plant}",
           "-p", "mode:=lockstep", "-p", "wait_for_subscribers:=2"]
    with tempfile.TemporaryDirectory() as tmp:
        if args.policy:
            ctl = [exe("symrl_learning", "policy"), "--ros-args", "-p", f"policy:={args.policy}"]
        else:
            proto = Path(tmp, "bench.yaml")
            actions = ", ".join(str(a) for a in plant.actions)
            proto.write_text(
                f"format: symrl.protocol/1\nname: bench\nplant: {args.plant}\nactions: [{actions}]\n"
                f"segments: [{{type: random_every_step, steps: {args.steps}, reset: none}}]\n"
            )
            ctl = [exe("symrl_learning", "excitation"), "--ros-args", "-p", f"protocol:={proto}"]
        rclpy.init()
        counter = Counter()
        procs = [subprocess.Popen(sim, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
                 subprocess.Popen(ctl, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
        try:
            deadline = time.monotonic() + 120
            while counter.n < args.steps and time.monotonic() < deadline:
                rclpy.spin_once(counter, timeout_sec=0.1)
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
    if counter.n < 2:
        sys.exit("no measurements received")
    rate = (counter.n - 1) / (counter.last - counter.first)
    controller = "policy node" if args.policy else "excitation node"
    print(f"{args.plant} lockstep over ROS with the {controller}: {counter.n} steps, "
          f"{rate:.0f} steps/s ({rate * plant.ts:.2f}x real time at Ts {plant.ts} s); target >= 1000 steps/s")


if __name__ == "__main__":
    main()
