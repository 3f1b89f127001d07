"""joint_bridge against fake_robot, both the installed executables, seen from a probe node over real topics.

Graph A: the arm at 100 Hz reporting its angle wrapped (a continuous joint), Float64MultiArray commands
(forward_command_controller), Ts 50 ms = 5 robot periods: decimation. Graph B: the robot at 30 Hz with
JointState commands (topic_based_ros2_control): Ts is 1.5 periods, so a timer with a staleness check.
"""

import math
import signal
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from symrl_msgs.msg import Command, Measurement
from symrl_msgs.srv import Reset

from symrl_common.processes import NodeGroup, executable, ros_args
from symrl_common.qos import COMMAND_QOS, MEASUREMENT_ALL_QOS

# serial (pytest.ini): judged by real-time timing, so scripts/test.sh runs it alone, not beside a second worker.
pytestmark = [pytest.mark.ros, pytest.mark.serial]

TS = 0.05
COMMANDS = "/effort_controller/commands"
ALL = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class Probe:
    """Hears the robot's joint states, the bridge's measurements and forwarded commands; sends commands."""

    def __init__(self, domain: int, command_type=Float64MultiArray):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node("probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.joint_states, self.measurements, self.forwarded, self.diagnostics = [], [], [], []
        self.answer = None  # u to answer each measurement with, or None
        self.sent = []  # (monotonic, u) of each command sent
        self.node.create_subscription(JointState, "/joint_states", self.joint_states.append, ALL)
        self.node.create_subscription(Measurement, "measurement", self.on_measurement, MEASUREMENT_ALL_QOS)
        self.node.create_subscription(command_type, COMMANDS, lambda m: self.forwarded.append((time.monotonic(), m)),
                                      ALL)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 10)
        self.pub = self.node.create_publisher(Command, "command", COMMAND_QOS)
        self.reset = self.node.create_client(Reset, "reset")

    def on_measurement(self, msg) -> None:
        self.measurements.append(msg)
        if self.answer is not None:
            self.send(self.answer, msg.step)

    def send(self, u, step=0) -> None:
        self.pub.publish(Command(step=step, u=u, action_index=-1, source="probe"))
        self.sent.append((time.monotonic(), u))

    def on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name.endswith("joint_bridge"):
                self.diagnostics.append({kv.key: kv.value for kv in status.values})

    def spin_for(self, seconds: float, group: NodeGroup | None = None) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)
            if group is not None:
                group.check()

    def spin_until(self, predicate, timeout_s: float, what: str) -> None:
        end = time.monotonic() + timeout_s
        while not predicate():
            assert time.monotonic() < end, f"timed out waiting for {what}"
            self.executor.spin_once(timeout_sec=0.005)

    def hear_samples_of(self, measurements) -> None:
        """Spin until the robot's samples behind ``measurements`` are heard too: the probe hears a sample and the
        bridge's measurement of it on two topics, and under load the measurement can come first."""
        last = stamp(measurements[-1])
        self.spin_until(lambda: any(stamp(js) >= last for js in self.joint_states), 5.0,
                        "the robot's samples of the last measurements")

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def bridge_cmd(**params):
    base = dict(joints=["arm_joint"], outputs=["alpha"], plant="arm", command_topic=COMMANDS, diagnostics_period=0.5)
    return [executable("symrl_ros2_control", "joint_bridge"), *ros_args(**{**base, **params})]


@pytest.fixture(scope="module")
def graph_a(ros_domain_module, tmp_path_factory):
    with NodeGroup(tmp_path_factory.mktemp("bridge_a")) as group:
        group.start("fake_robot", [executable("symrl_ros2_control", "fake_robot"), *ros_args(wrap_position=True)])
        bridge = group.start("joint_bridge", bridge_cmd(continuous=["arm_joint"]))
        probe = Probe(ros_domain_module)
        try:
            probe.spin_until(lambda: len(probe.measurements) >= 5, 30, "the bridge's first measurements")
            yield group, bridge, probe
        finally:
            probe.close()


def test_measurements_are_the_robots_own_samples_on_the_ts_grid(graph_a):
    group, _, probe = graph_a
    probe.measurements.clear()
    probe.spin_for(2.0, group)
    meas = list(probe.measurements)
    assert len(meas) >= 35  # 40 expected in 2 s
    probe.hear_samples_of(meas)
    steps = np.array([m.step for m in meas])
    assert np.all(np.diff(steps) == 1)
    stamps = np.array([stamp(m) for m in meas])
    # Every 5th robot sample, stamped as the robot stamped it: exactly Ts apart.
    assert np.allclose(np.diff(stamps), TS, atol=1e-6), np.diff(stamps)
    robot = {round(stamp(js), 6): js.position[0] for js in probe.joint_states}
    for m in meas[-20:]:
        assert round(stamp(m), 6) in robot
        assert list(m.names) == ["alpha"]
        turns = (m.y[0] - robot[round(stamp(m), 6)]) / (2 * math.pi)
        assert abs(turns - round(turns)) < 1e-9  # the robot's angle, unwrapped


def test_commands_are_clipped_forwarded_and_reported_as_applied(graph_a):
    group, _, probe = graph_a
    probe.forwarded.clear()
    probe.answer = 7.5  # over the arm's 5 V
    probe.spin_for(3.0, group)
    probe.answer = None
    values = [m.data.tolist() for _, m in probe.forwarded]
    assert values and values.count([5.0]) >= 0.9 * len(values)
    later = [m for m in probe.measurements[-30:]]
    assert all(m.u_applied == 5.0 for m in later[-20:-2])
    # 5 V spins the arm over the top: the robot's angle wraps, the measurement goes on.
    wrapped = np.array([js.position[0] for js in probe.joint_states[-300:]])
    assert np.max(np.abs(np.diff(wrapped))) > 5.0  # a wrap from pi to -pi
    y = np.array([m.y[0] for m in later])
    assert y[-1] - y[0] > 2 * math.pi and np.all(np.diff(y) > 0)


def test_non_finite_commands_are_refused(graph_a):
    group, _, probe = graph_a
    probe.forwarded.clear()
    for _ in range(3):
        probe.send(math.nan)
        probe.spin_for(0.02, group)
    probe.spin_for(0.5, group)
    assert all(math.isfinite(v) for _, m in probe.forwarded for v in m.data)
    probe.spin_until(lambda: probe.diagnostics and int(probe.diagnostics[-1]["refused_commands"]) >= 3, 3,
                     "diagnostics counting the refused commands")


def test_the_watchdog_sends_the_safe_input_within_two_periods(graph_a):
    group, _, probe = graph_a
    lags = []
    for _ in range(3):
        probe.answer = 3.0
        probe.spin_for(1.0, group)
        probe.answer = None
        probe.forwarded.clear()
        last = probe.sent[-1][0]
        probe.spin_until(lambda: any(m.data.tolist() == [0.0] for _, m in probe.forwarded), 2.0, "the safe input")
        lags.append(next(t for t, m in probe.forwarded if m.data.tolist() == [0.0]) - last)
    # From the probe sending its last command to the probe hearing the safe input: both hops included.
    print(f"watchdog: safe input heard {[round(v * 1e3, 1) for v in lags]} ms after the last command")
    assert max(lags) <= 2 * TS, lags


def test_reset_is_refused_with_the_reason(graph_a):
    _, _, probe = graph_a
    probe.spin_until(lambda: probe.reset.service_is_ready(), 10, "the reset service")
    future = probe.reset.call_async(Reset.Request(state=[0.5, 0.0]))
    probe.spin_until(future.done, 5, "the reset answer")
    assert future.result().success is False
    assert "free runs" in future.result().message


def test_diagnostics_say_how_it_samples(graph_a):
    _, _, probe = graph_a
    probe.diagnostics.clear()
    probe.spin_until(lambda: probe.diagnostics, 3, "diagnostics")
    d = probe.diagnostics[-1]
    assert abs(float(d["robot_period_ms"]) - 10.0) < 0.1
    assert d["sampling"] == "decimate" and int(d["watchdog_trips"]) >= 3 and int(d["lost_steps"]) == 0
    assert float(d["sample_latency_p99_ms"]) < 5.0 and float(d["command_latency_p99_ms"]) < 5.0


def test_shutdown_leaves_the_robot_with_the_safe_input(graph_a):
    group, bridge, probe = graph_a
    probe.answer = 4.0
    probe.spin_for(0.5, group)
    probe.answer = None
    probe.forwarded.clear()
    bridge.expect_exit = True  # it exits 0 on SIGINT
    bridge.proc.send_signal(signal.SIGINT)
    probe.spin_until(lambda: any(m.data.tolist() == [0.0] for _, m in probe.forwarded), 2.0, "the safe input")
    assert group.wait(bridge, timeout_s=10) == 0


def test_joint_state_commands_and_timer_sampling(ros_domain, tmp_path):
    """A 30 Hz robot: Ts = 1.5 periods, so a timer at Ts takes the newest sample, and none once the robot stops;
    velocities as extra outputs."""
    with NodeGroup(tmp_path) as group:
        robot = group.start("fake_robot", [executable("symrl_ros2_control", "fake_robot"),
                                           *ros_args(rate_hz=30.0, command_type="joint_state", command_topic=COMMANDS,
                                                     wrap_position=False)])
        group.start("joint_bridge", bridge_cmd(command_type="joint_state", command_field="effort", velocities=True))
        probe = Probe(ros_domain, command_type=JointState)
        try:
            probe.spin_until(lambda: len(probe.measurements) >= 5, 30, "the bridge's first measurements")
            probe.answer = 2.0
            probe.spin_for(2.0, group)
            probe.answer = None
            fwd = [m for _, m in probe.forwarded if list(m.effort) == [2.0]]
            assert fwd and all(list(m.name) == ["arm_joint"] and not m.position for m in fwd)
            meas = list(probe.measurements)
            probe.hear_samples_of(meas)
            robot_samples = {round(stamp(js), 6): js for js in probe.joint_states}
            for m in meas[-20:]:  # the robot's samples, its stamps; velocities as extra outputs
                js = robot_samples[round(stamp(m), 6)]
                assert list(m.names) == ["alpha", "alpha_dot"] and list(m.y) == [js.position[0], js.velocity[0]]
            # A tick whose newest sample is stale publishes nothing: its step is left out (the learner sees a gap).
            # Under the whole suite's load a 30 Hz robot process stalled once for 300 ms (6 steps left out).
            steps = np.array([m.step for m in meas])
            assert np.all(np.diff(steps) >= 1) and len(steps) >= 0.8 * (steps[-1] - steps[0] + 1), steps
            assert meas[-1].y[0] - meas[0].y[0] > 0.3  # 2 V through the JointState commands moves the arm
            group.stop(robot)
            probe.spin_for(0.3)
            count = len(probe.measurements)
            probe.diagnostics.clear()
            probe.spin_until(lambda: probe.diagnostics, 3, "diagnostics")
            assert len(probe.measurements) == count  # no stale sample published again
            d = probe.diagnostics[-1]
            assert d["sampling"] == "timer" and int(d["stale_ticks"]) > 0
            assert abs(float(d["robot_period_ms"]) - 1000 / 30) < 0.1
        finally:
            probe.close()


def test_bad_parameters_are_named_at_start(ros_domain, tmp_path):
    with NodeGroup(tmp_path) as group:
        for name, cmd, why in (("no_joints", bridge_cmd(joints=["a", "b"], outputs=["alpha"]),
                                "parameter outputs: 1 name(s) for 2 joint(s)"),
                               ("no_ts", bridge_cmd(plant="nonesuch"), "parameter plant: 'nonesuch' is not a symrl plant")):
            node = group.start(name, cmd, expect_exit=True)
            assert node.proc.wait(timeout=20) == 2 and why in group.tail(node)
