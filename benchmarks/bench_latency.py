"""Latency of the driver on the emulator, measured against the emulator's true clock.

    python benchmarks/bench_latency.py --seconds 30
    python benchmarks/bench_latency.py --preset tiny      # a smoke run: 3 s

Starts an emulator and the installed driver, and a controller node that answers
every measurement with a random level of the paper's 11 (like the real-rig
excitation). Because the emulator's device clock is the host's CLOCK_MONOTONIC
from a known epoch, the true sampling instant of every step is known here (the
driver itself never uses that). Reports, p50 / p99 / max:

- sample -> controller: true sampling instant to the controller's callback;
- sample -> device: true sampling instant to the controller's answer arriving at
  the device (the emulator's receive time) -- well under Ts means the only
  actuation delay is the device's latch at the next tick;
- the driver's own device-to-publish figure from /diagnostics;
- stamp error: Measurement.header.stamp minus the true sampling instant;
- frame rate and lost frames.

The figures are printed as JSON, then the target's line: every controller answer at the device well
within the sample period (sample -> device p99 below Ts, 50 ms), so that it acts at the next tick.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time

import common
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from symrl_msgs.msg import Command, Measurement

from symrl_common.processes import executable
from symrl_common.qos import COMMAND_QOS, MEASUREMENT_SUB_QOS
from symrl_pendulum_driver.side_channel import SideChannel

TS_MS = 50.0  # the rig's sample period: an answer later than that misses the next tick


def _pct(values, q):
    data = sorted(values)
    return data[max(0, min(len(data) - 1, int(round(q / 100 * len(data))) - 1))] if data else float("nan")


def _summary(values_s):
    ms = [v * 1e3 for v in values_s]
    return dict(n=len(ms), p50_ms=_pct(ms, 50), p99_ms=_pct(ms, 99), max_ms=max(ms) if ms else float("nan"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_preset(ap)
    ap.add_argument("--seconds", type=float, help="seconds measured (default 30; --preset tiny: 3)")
    ap.add_argument("--json", help="also write the figures here")
    args = common.sized(ap.parse_args(argv), {"seconds": 30.0}, {"seconds": 3.0})
    common.print_machine()

    work = tempfile.mkdtemp(prefix="pend-bench-")
    link, sock = os.path.join(work, "rig.tty"), os.path.join(work, "rig.sock")
    emu = subprocess.Popen([executable("symrl_pendulum_driver", "emulator"), "--link", link, "--side-channel", sock],
                           stdout=subprocess.PIPE, text=True)
    json.loads(emu.stdout.readline())
    driver = subprocess.Popen([executable("symrl_pendulum_driver", "driver"), "--ros-args", "-r", "__ns:=/bench", "-p", f"port:={link}"])
    rclpy.init()
    node = rclpy.create_node("bench_controller", namespace="/bench")
    pub = node.create_publisher(Command, "command", COMMAND_QOS)
    rng = random.Random(0)
    levels = [float(v) for v in range(-5, 6)]
    received = []  # (monotonic ns at callback, step, stamp ns)
    diags = []

    def on_measurement(msg):
        now = time.monotonic_ns()
        cmd = Command()
        cmd.header.stamp = node.get_clock().now().to_msg()
        cmd.step = msg.step
        cmd.u = rng.choice(levels)
        cmd.action_index = levels.index(cmd.u)
        cmd.source = "bench"
        pub.publish(cmd)
        received.append((now, msg.step, msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec))

    def on_diag(msg):
        for st in msg.status:
            if st.name.startswith("/bench/"):
                diags.append({kv.key: kv.value for kv in st.values})

    node.create_subscription(Measurement, "measurement", on_measurement, MEASUREMENT_SUB_QOS)
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    side = SideChannel(sock)
    try:
        end = time.monotonic() + 20.0
        while not received and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        if not received:
            print("bench: no measurement from the driver", file=sys.stderr)
            return 1
        print(f"bench: streaming; measuring for {args.seconds} s", file=sys.stderr)
        received.clear()
        t_start = time.monotonic()
        while time.monotonic() - t_start < args.seconds:
            rclpy.spin_once(node, timeout_sec=0.05)
        st = side.status()
        hist = side.history(4096)  # the emulator keeps the newest 4096 set-points
    finally:
        driver.send_signal(signal.SIGINT)
        driver.wait(10)
        side.request("quit")
        emu.wait(5)
        node.destroy_node()
        rclpy.try_shutdown()

    epoch, t0_us, ts_us = st["epoch_monotonic_ns"], st["stream_t0_us"], st["config"]["ts_us"]
    sys_minus_mono = time.time_ns() - time.monotonic_ns()  # both clocks of this same host

    def true_ns(step):
        return epoch + (t0_us + step * ts_us) * 1000

    to_callback = [(t - true_ns(step)) / 1e9 for t, step, _ in received]
    stamp_err = [(stamp - sys_minus_mono - true_ns(step)) / 1e9 for _, step, stamp in received]
    # In each interval the driver first repeats its set-point, then the controller's
    # answer to that interval's sample arrives: the last LATCHED one is the answer.
    received_steps = {step for _, step, _ in received}
    last_in_interval = {}
    for sp in hist["setpoints"]:
        if sp["mode"] == 0 and sp["t_us"] >= t0_us:
            last_in_interval[(sp["t_us"] - t0_us) // ts_us] = sp["t_us"]
    to_device = [
        (t_us - (t0_us + step * ts_us)) / 1e6 for step, t_us in last_in_interval.items() if step in received_steps
    ]
    steps = [s for _, s, _ in received]
    expected = steps[-1] - steps[0] + 1
    figures = dict(
        machine=common.machine_line(),
        seconds=args.seconds,
        samples=len(steps),
        frame_rate_hz=(len(steps) - 1) / ((received[-1][0] - received[0][0]) / 1e9),
        missing_steps=expected - len(set(steps)),
        sample_to_controller=_summary(to_callback),
        sample_to_device=_summary(to_device),
        stamp_error=_summary(stamp_err),
        driver_diagnostics={k: diags[-1].get(k) for k in ("latency_p50_ms", "latency_p99_ms", "latency_max_ms", "latency_samples", "frame_rate_hz", "lost_frames", "crc_errors")} if diags else None,
    )
    text = json.dumps(figures, indent=1)
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(text + "\n")
    p99 = figures["sample_to_device"]["p99_ms"]
    ok = p99 < TS_MS
    print(f"sample -> device p99 {p99:.2f} ms (target < Ts {TS_MS:g} ms: {'met' if ok else 'NOT met'})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
