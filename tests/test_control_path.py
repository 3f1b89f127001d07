"""control_path.spin: the control subscription on the calling thread, the rest on an executor thread."""

import signal
import subprocess
import threading
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64
from symrl_msgs.msg import Command, Measurement
from symrl_msgs.srv import Reset

from symrl_common import control_path
from symrl_common.qos import COMMAND_QOS, MEASUREMENT_SUB_QOS
from symrl_plants.specs import make_plant

# serial (pytest.ini): judged by real-time timing, so scripts/test.sh runs it alone, not beside a second worker.
pytestmark = pytest.mark.serial


def test_spin_serves_the_subscription_under_the_lock_and_the_timers_beside_it(rclpy_context):
    node = Node("served", context=rclpy_context)
    lock = threading.Lock()
    got, ticks, threads = [], [], set()

    def on_msg(msg):
        got.append((msg.data, lock.locked()))
        threads.add(threading.current_thread().name)

    sub = node.create_subscription(Float64, "x", on_msg, 10, callback_group=control_path.ControlPathGroup())
    node.create_timer(0.02, lambda: ticks.append(threading.current_thread().name))
    talker = Node("talker", context=rclpy_context)
    pub = talker.create_publisher(Float64, "x", 10)
    errors = []

    def run():
        try:
            control_path.spin(node, sub, lock)
        except BaseException as err:  # noqa: B036 - the test checks which one
            errors.append(err)

    server = threading.Thread(target=run, name="control")
    server.start()
    try:
        deadline = time.monotonic() + 10
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        for i in range(20):
            pub.publish(Float64(data=float(i)))
            time.sleep(0.005)
        deadline = time.monotonic() + 5
        while len(got) < 20 and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        rclpy.try_shutdown(context=rclpy_context)
        server.join(timeout=5)
    assert not server.is_alive(), "spin did not return after the context was shut down"
    assert [type(e) for e in errors] == [ExternalShutdownException]
    assert [d for d, _ in got] == [float(i) for i in range(20)]
    assert all(locked for _, locked in got), "the callback ran without the lock"
    assert threads == {"control"}
    assert ticks and set(ticks) != {"control"}, "the timer must run on the executor thread"
    # After spin, executors serve the subscription again.
    assert sub.callback_group.can_execute(sub)


def test_plain_executors_skip_the_subscription_only_while_it_is_served():
    group = control_path.ControlPathGroup()
    assert group.can_execute(None) and group.beginning_execution(None)
    group.served_elsewhere = True
    assert not group.can_execute(None) and not group.beginning_execution(None)


def test_spin_refuses_a_subscription_outside_a_control_path_group(rclpy_context):
    node = Node("wrong", context=rclpy_context)
    sub = node.create_subscription(Float64, "x", lambda m: None, 10)
    with pytest.raises(TypeError, match="ControlPathGroup"):
        control_path.spin(node, sub, threading.Lock())


class Controller(Node):
    def __init__(self, context):
        super().__init__("ctl", context=context)
        self.received = []
        self.pub = self.create_publisher(Command, "command", COMMAND_QOS)
        self.create_subscription(Measurement, "measurement", self.on_meas, MEASUREMENT_SUB_QOS)
        self.reset = self.create_client(Reset, "reset")
        self.answer = True

    def on_meas(self, msg):
        self.received.append(msg)
        if self.answer:
            self.pub.publish(Command(step=msg.step, u=0.5 * np.sin(msg.step), action_index=-1))


def test_the_installed_plant_serves_commands_resets_and_sigint(rclpy_context, spin_until, installed_exe):
    """plant_sim as an executable: lockstep exact through a reset (the service runs beside the control path)."""
    proc = subprocess.Popen(
        [installed_exe("symrl_plants", "plant_sim"), "--ros-args", "-p", "plant:=arm", "-p", "mode:=lockstep"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    ctl = Controller(rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(ctl)
    try:
        assert spin_until(ex, lambda: len(ctl.received) >= 50, 20.0)
        ctl.answer = False  # hold the plant at its next step while resetting
        assert ctl.reset.wait_for_service(timeout_sec=5.0)
        start = [0.3, -0.1]
        n_before = len(ctl.received)
        fut = ctl.reset.call_async(Reset.Request(state=start))
        assert spin_until(ex, fut.done, 5.0) and fut.result().success
        assert spin_until(ex, lambda: any(m.step == 0 for m in ctl.received[n_before:]), 5.0)
        ctl.answer = True
        first = next(i for i in range(n_before, len(ctl.received)) if ctl.received[i].step == 0)
        last = ctl.received[-1]
        ctl.pub.publish(Command(step=last.step, u=0.5 * np.sin(last.step), action_index=-1))
        assert spin_until(ex, lambda: len(ctl.received) >= first + 40, 10.0)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
            pytest.fail(f"plant_sim did not stop on SIGINT:\n{out}")
    assert proc.returncode == 0, out
    plant = make_plant("arm")
    x = np.array(start)
    for m in ctl.received[first:first + 40]:
        assert m.y.tolist() == plant.output(x).tolist()
        x = plant.step(x, plant.saturate(0.5 * np.sin(m.step)))
