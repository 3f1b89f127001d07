#!/usr/bin/env python3
"""What joint_bridge adds to the loop's latency (issue 28's target: at most 1 ms p99 each way).

  source scripts/env.sh
  python benchmarks/bench_bridge.py              # 60 s each: ~1200 measurements and ~1200 commands
  python benchmarks/bench_bridge.py --seconds 10
  python benchmarks/bench_bridge.py --preset tiny # a smoke run: 2 s each

The probe (this process) plays the robot: it publishes JointState at 100 Hz, stamped when sent, as
joint_state_broadcaster would, and answers each measurement with a Command, as the policy would. It
also subscribes to its own JointState and Command topics, so each message reaches it twice: straight
from itself (one DDS hop) and through the installed joint_bridge process (a hop in, the bridge, a hop
out). The bridge's added latency is the difference of the two arrival times (the middleware's receive
stamps) of the same sample
(a measurement is matched to its JointState by stamp) and of the same command (the first forwarded one of
its value after it). The bridge's own figures (callback in to publish out, its /diagnostics)
are printed beside them, and so is a null relay measured the same way right after: a node with the same
subscriptions, QoS and spin (symrl_common.control_path) that republishes and does nothing else, the floor of
any Python node in between on this machine.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import threading
import time
from pathlib import Path

import common
import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from symrl_msgs.msg import Command, Measurement

from symrl_common import control_path, node_main
from symrl_common.processes import NodeDied, NodeGroup, executable, ros_args
from symrl_common.qos import COMMAND_QOS, MEASUREMENT_ALL_QOS, MEASUREMENT_PUB_QOS

TARGET_MS = 1.0
RATE_HZ = 100.0
COMMANDS = "/effort_controller/commands"
DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def key(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Probe(Node):
    def __init__(self):
        super().__init__("bench_bridge_probe")
        self.js_pub = self.create_publisher(JointState, "/joint_states", DEEP)
        self.cmd_pub = self.create_publisher(Command, "command", COMMAND_QOS)
        self.own_sample, self.bridged_sample = {}, {}  # JointState stamp -> arrival (s)
        self.sent_out = {}  # JointState stamp -> when the relay handed its measurement to the middleware (s)
        self.own_command, self.forwarded = [], []  # arrivals, in order
        self.diagnostics = {}
        self.answering = False
        self.create_subscription(JointState, "/joint_states", self.on_own_sample, qos_profile_sensor_data)
        self.create_subscription(Measurement, "measurement", self.on_measurement, MEASUREMENT_ALL_QOS)
        self.create_subscription(Command, "command", self.on_own_command, DEEP)
        self.create_subscription(Float64MultiArray, COMMANDS, self.on_forwarded, DEEP)
        self.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 10)
        self.angle = 0.0

    def publish_sample(self) -> None:
        self.angle += 0.001
        msg = JointState(name=["arm_joint"], position=[math.remainder(self.angle, 2 * math.pi)], velocity=[0.1])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.js_pub.publish(msg)

    # Arrival times are the middleware's (MessageInfo received_timestamp, ns): what the probe's own
    # executor does before it runs a callback does not count against the bridge.
    def on_own_sample(self, msg, info) -> None:
        self.own_sample[key(msg.header.stamp)] = info["received_timestamp"] * 1e-9

    def on_measurement(self, msg, info) -> None:
        self.bridged_sample[key(msg.header.stamp)] = info["received_timestamp"] * 1e-9
        self.sent_out[key(msg.header.stamp)] = info["source_timestamp"] * 1e-9
        if self.answering:
            self.cmd_pub.publish(Command(step=msg.step, u=float(msg.step % 11 - 5), action_index=-1, source="bench"))

    def on_own_command(self, msg, info) -> None:
        self.own_command.append((info["received_timestamp"] * 1e-9, msg.u))

    def on_forwarded(self, msg, info) -> None:
        self.forwarded.append((info["received_timestamp"] * 1e-9, msg.data[0]))

    def on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name.endswith("joint_bridge"):
                self.diagnostics = {kv.key: kv.value for kv in status.values}


def figures(ms: np.ndarray) -> str:
    s = common.spread(ms)
    return f"p50 {s['p50_ms']:.3f} ms, p99 {s['p99_ms']:.3f} ms, max {s['max_ms']:.3f} ms over {s['n']}"


class NullRelay(Node):
    """The floor of any Python node between robot and symrl: the same subscription, QoS, spin and every 5th
    sample republished as a Measurement and each Command as a Float64MultiArray, with nothing else done."""

    def __init__(self):
        super().__init__("null_relay")
        self.lock = threading.Lock()
        self.n = 0
        self.pub = self.create_publisher(Measurement, "measurement", MEASUREMENT_PUB_QOS)
        self.out = self.create_publisher(Float64MultiArray, COMMANDS, DEEP)
        group = control_path.ControlPathGroup()
        self.sub = (self.create_subscription(JointState, "/joint_states", self.on_sample, qos_profile_sensor_data,
                                             callback_group=group),
                    self.create_subscription(Command, "command", self.on_command, COMMAND_QOS, callback_group=group))

    def on_sample(self, msg) -> None:
        self.n += 1
        if self.n % 5 == 0:
            out = Measurement(step=self.n // 5, names=["alpha"], y=[msg.position[0]], u_applied=0.0)
            out.header.stamp = msg.header.stamp
            self.pub.publish(out)

    def on_command(self, msg) -> None:
        self.out.publish(Float64MultiArray(data=[msg.u]))


def measure(node_cmd: list[str], seconds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """(sample ms, of which before the measurement left the relay ms, command ms, the relay's last diagnostics)
    with ``node_cmd`` between the probe and itself."""
    with tempfile.TemporaryDirectory() as logs, NodeGroup(Path(logs)) as group:
        group.start("relay", node_cmd)
        rclpy.init()
        probe = Probe()
        next_at = time.monotonic()
        warmup_end = time.monotonic() + 3.0  # the bridge's period estimate and the discovery
        end = warmup_end + seconds
        try:
            while time.monotonic() < end:
                now = time.monotonic()
                if now >= next_at:
                    probe.publish_sample()
                    next_at += 1.0 / RATE_HZ
                if now > warmup_end and not probe.answering:
                    probe.answering = True
                    probe.own_sample.clear(), probe.bridged_sample.clear(), probe.sent_out.clear()
                    probe.own_command.clear(), probe.forwarded.clear()
                rclpy.spin_once(probe, timeout_sec=max(0.0, min(next_at - time.monotonic(), 0.002)))
                group.check()
            probe.answering = False
            t_drain = time.monotonic() + 0.5
            while time.monotonic() < t_drain:
                rclpy.spin_once(probe, timeout_sec=0.01)
        finally:
            probe.destroy_node()
            rclpy.try_shutdown()
    both = [k for k in probe.bridged_sample if k in probe.own_sample]
    sample_ms = np.array([(probe.bridged_sample[k] - probe.own_sample[k]) * 1e3 for k in both])
    # The sample reached the relay's process about when it reached the probe (one write to both readers);
    # the measurement's source stamp is when the relay handed it to the middleware. Between the two: waking,
    # taking, the callback, publishing; after it, the hop out to the subscriber.
    inside_ms = np.array([(probe.sent_out[k] - probe.own_sample[k]) * 1e3 for k in both])
    # Each command sent, with the first forwarded one after it of the same value (forwarded in order, each
    # clipped: all within [-5, 5] here; a watchdog's safe input in between is skipped).
    command_ms, j = [], 0
    for t_sent, u in probe.own_command:
        while j < len(probe.forwarded) and (probe.forwarded[j][0] < t_sent or probe.forwarded[j][1] != u):
            j += 1
        if j == len(probe.forwarded):
            break
        command_ms.append((probe.forwarded[j][0] - t_sent) * 1e3)
        j += 1
    if len(sample_ms) < 10 or len(command_ms) < 0.95 * len(probe.own_command):
        raise RuntimeError(f"only {len(sample_ms)} samples and {len(command_ms)} of {len(probe.own_command)} "
                           "commands came through")
    return sample_ms, inside_ms, np.array(command_ms), probe.diagnostics


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_preset(ap)
    ap.add_argument("--seconds", type=float, help="seconds per node measured (default 60; --preset tiny: 2)")
    ap.add_argument("--null-relay", action="store_true", help=argparse.SUPPRESS)  # run as the null relay node
    args = common.sized(ap.parse_args(argv), {"seconds": 60.0}, {"seconds": 2.0})
    if args.null_relay:
        node_main.run(NullRelay, "null_relay")
        return 0
    common.print_machine()
    bridge = [executable("symrl_ros2_control", "joint_bridge"),
              *ros_args(joints=["arm_joint"], outputs=["alpha"], continuous=["arm_joint"], plant="arm",
                        command_topic=COMMANDS, watchdog_s=10.0)]
    try:
        b_sample, b_inside, b_command, d = measure(bridge, args.seconds)
        r_sample, r_inside, r_command, _ = measure([sys.executable, str(Path(__file__).resolve()), "--null-relay"], args.seconds)
    except (RuntimeError, NodeDied) as err:
        print(f"bench_bridge: {err}", file=sys.stderr)
        return 1
    print(f"joint_bridge, robot at {RATE_HZ:g} Hz, Ts 50 ms, {args.seconds:g} s each; added latency (target p99 <= "
          f"{TARGET_MS} ms), beside a null relay (the same node doing nothing else):")
    for what, b, r in (("robot sample -> measurement", b_sample, r_sample),
                       ("command -> Float64MultiArray", b_command, r_command)):
        print(f"  {what}: joint_bridge {figures(b)}")
        print(f"  {' ' * len(what)}  null relay   {figures(r)}; p99 ratio {np.percentile(b, 99) / np.percentile(r, 99):.2f}")
    print(f"  of the sample's: until the measurement left the node: joint_bridge {figures(b_inside)}; null relay "
          f"{figures(r_inside)}")
    print(f"  inside the bridge (its diagnostics, callback in to publish out): sample p50 "
          f"{d.get('sample_latency_p50_ms')} p99 {d.get('sample_latency_p99_ms')} ms, command p50 "
          f"{d.get('command_latency_p50_ms')} p99 {d.get('command_latency_p99_ms')} ms, lost steps "
          f"{d.get('lost_steps')}, watchdog trips {d.get('watchdog_trips')}")
    ok = np.percentile(b_sample, 99) <= TARGET_MS and np.percentile(b_command, 99) <= TARGET_MS
    print("  within target" if ok else "  OVER TARGET")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
