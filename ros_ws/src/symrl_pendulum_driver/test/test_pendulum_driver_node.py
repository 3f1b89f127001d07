"""The installed driver executable and the emulator as real processes, seen from ROS.

One module-wide ROS domain of our own (60-79, localhost discovery); each graph
lives in its own namespace, so the graphs of this module never mix either.
"""

import math
import os
import signal
import subprocess
import threading
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger
from symrl_msgs.msg import Command, Measurement
from symrl_msgs.srv import Reset

from symrl_common.processes import executable
from symrl_common.qos import COMMAND_QOS, MEASUREMENT_SUB_QOS

# serial (pytest.ini): judged by real-time timing, so scripts/test.sh runs it alone, not beside a second worker.
pytestmark = [pytest.mark.ros, pytest.mark.serial]

TS = 0.05


def driver_exe() -> str:
    return executable("symrl_pendulum_driver", "driver")  # what `ros2 run symrl_pendulum_driver driver` runs


def _param(value) -> str:
    return ("true" if value else "false") if isinstance(value, bool) else str(value)


class Driver:
    """The driver executable in namespace `ns`, its output in logdir."""

    def __init__(self, ns: str, logdir, **params):
        args = [driver_exe(), "--ros-args", "-r", f"__ns:={ns}"]
        for name, value in params.items():
            args += ["-p", f"{name}:={_param(value)}"]
        self.log_path = logdir / f"driver{ns.replace('/', '_')}.log"
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(args, stdout=self._log, stderr=subprocess.STDOUT, env=dict(os.environ, PYTHONUNBUFFERED="1"))

    def log(self) -> str:
        return self.log_path.read_text()

    def stop(self, sig=signal.SIGINT, timeout=5.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


class Probe:
    """A test node beside the driver: listens, commands, calls services."""

    def __init__(self, domain: int, ns: str):
        self.ns = ns
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("probe", namespace=ns, context=self.ctx)
        self.meas = []  # (receive monotonic ns, Measurement)
        self.diag = []  # (receive monotonic ns, DiagnosticStatus) of our driver only
        self.events = []  # TransitionEvent goal labels
        self.answer = None  # msg -> u or None: a controller answering each measurement
        self.last_command_ns = None
        n = self.node
        self.cmd_pub = n.create_publisher(Command, "command", COMMAND_QOS)
        n.create_subscription(Measurement, "measurement", self._on_meas, MEASUREMENT_SUB_QOS)
        n.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        n.create_subscription(TransitionEvent, "pendulum_driver/transition_event", lambda m: self.events.append(m.goal_state.label), 10)
        self.reset = n.create_client(Reset, "reset")
        self.clear_estop = n.create_client(Trigger, "clear_estop")
        self.estop = n.create_client(Trigger, "estop")
        self.get_state = n.create_client(GetState, "pendulum_driver/get_state")
        self.change_state = n.create_client(ChangeState, "pendulum_driver/change_state")
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(n)
        self._run = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while self._run and self.ctx.ok():
            self.executor.spin_once(timeout_sec=0.02)

    def _on_meas(self, msg):
        self.meas.append((time.monotonic_ns(), msg))
        answer = self.answer
        if answer is not None:
            u = answer(msg)
            if u is not None:
                self.command(u, msg.step)

    def _on_diag(self, msg):
        for status in msg.status:
            if status.name.startswith(f"{self.ns}/pendulum_driver"):
                self.diag.append((time.monotonic_ns(), status))

    def command(self, u, step=0):
        msg = Command()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.step = step
        msg.u = float(u)
        msg.action_index = -1
        msg.source = "test"
        self.cmd_pub.publish(msg)
        self.last_command_ns = time.monotonic_ns()

    def call(self, client, request, timeout=5.0):
        assert client.wait_for_service(timeout_sec=timeout), f"service {client.srv_name} not available"
        future = client.call_async(request)
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            time.sleep(0.005)
        assert future.done(), f"no answer from {client.srv_name}"
        return future.result()

    def lifecycle(self) -> str:
        return self.call(self.get_state, GetState.Request()).current_state.label

    def transition(self, transition_id) -> bool:
        req = ChangeState.Request()
        req.transition = Transition(id=transition_id)
        return self.call(self.change_state, req).success

    def steps_since(self, t_ns):
        return [m.step for t, m in self.meas if t >= t_ns]

    def latest(self):
        return self.meas[-1][1] if self.meas else None

    @staticmethod
    def values(status: DiagnosticStatus) -> dict:
        return {kv.key: kv.value for kv in status.values}

    def close(self):
        self._run = False
        self._thread.join(2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def make_graph(ros_domain_module, module_tmp, emulator_factory, wait_for):
    """make_graph(ns, *emulator_args, start_emulator=True, **driver_params) -> (emulator, driver, probe)."""
    made = []

    def make(ns, *emulator_args, start_emulator=True, **params):
        emu = emulator_factory(*emulator_args, name=ns.strip("/")) if start_emulator else None
        params.setdefault("port", emu.link if emu else str(module_tmp / f"{ns.strip('/')}.tty"))
        probe = Probe(ros_domain_module, ns)
        driver = Driver(ns, module_tmp, **params)
        made.append((driver, probe))
        return emu, driver, probe

    yield make
    for driver, probe in made:
        driver.stop()
        probe.close()


def wait_streaming(probe, driver, wait_for, n=3, timeout=15.0):
    try:
        wait_for(lambda: len(probe.meas) >= n, timeout, "measurements from the driver")
    except AssertionError:
        raise AssertionError(f"no measurements; driver log:\n{driver.log()}") from None


def test_streams_at_ts_with_calibrated_angle_and_applies_commands(make_graph, wait_for):
    emu, driver, probe = make_graph("/rig", "--encoder-zero", "300", "--encoder-direction", "-1", zero_offset=300, direction=-1)
    wait_streaming(probe, driver, wait_for)
    assert probe.lifecycle() == "active"
    t0 = time.monotonic_ns()
    time.sleep(1.0)
    window = [(t, m) for t, m in probe.meas if t >= t0]
    steps = [m.step for _, m in window]
    assert 17 <= len(steps) <= 22 and steps == list(range(steps[0], steps[0] + len(steps)))
    assert all(m.names == ["alpha"] and len(m.y) == 1 for _, m in window)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in window]
    assert all(abs((b - a) - TS) < 0.005 for a, b in zip(stamps, stamps[1:]))  # the device's clock
    now = probe.node.get_clock().now().nanoseconds * 1e-9
    assert 0.0 <= now - stamps[-1] < 0.2  # a sampling instant, just past

    # alpha = 0 down, pi up, through the driver's calibration of the emulator's encoder.
    emu.side.place(math.pi)
    wait_for(lambda: abs(probe.latest().y[0] - math.pi) < 0.01, 0.5, "alpha = pi after placing upright")
    n = len(probe.meas)
    wait_for(lambda: len(probe.meas) > n, 0.5, "a second sample upright")
    emu.side.place(0.0)  # two teleports a sample apart: single velocity spikes, no e-stop

    # A controller answering each sample: its answer to k is u_applied of k + 2.
    answers = {}

    def controller(msg):
        answers[msg.step] = 2.0 if msg.step % 2 else -1.0
        return answers[msg.step]

    probe.answer = controller
    t1 = time.monotonic_ns()
    time.sleep(1.0)
    probe.answer = None
    # The latch rule through ROS: the last set-point the device received in interval j
    # (from the emulator's log) is u_applied of step j + 2.
    st = emu.side.status()
    t0, ts_us = st["stream_t0_us"], st["config"]["ts_us"]
    latched = {}
    for sp in emu.side.history(4096)["setpoints"]:
        if sp["mode"] == 0 and sp["t_us"] > t0:
            latched[(sp["t_us"] - t0 - 1) // ts_us] = sp["v"]
    got = {m.step: m.u_applied for t, m in probe.meas if t >= t1}
    checked = [j for j in latched if j + 2 in got and j in answers]
    assert len(checked) >= 15
    assert all(got[j + 2] == latched[j] for j in checked), [(j, latched[j], got[j + 2]) for j in checked]
    # Answers alternate, so the value tells the controller's answer from the repeat.
    on_time = [k for k in answers if latched.get(k) == answers[k]]
    assert len(on_time) >= 0.5 * len(answers), (len(on_time), len(answers))

    # Clipped to the limits; NaN and inf refused, never sent, the host watchdog zeroes.
    probe.answer = lambda m: 9.0
    wait_for(lambda: probe.latest().u_applied == 5.0, 0.5, "u_applied clipped to 5 V")
    probe.answer = lambda m: math.nan if m.step % 2 else math.inf
    wait_for(lambda: probe.latest().u_applied == 0.0, 0.6, "0 V after refusing non-finite commands")
    probe.answer = None
    assert emu.side.status()["counters"]["nonfinite_setpoints"] == 0
    try:
        wait_for(lambda: probe.diag and int(Probe.values(probe.diag[-1][1])["rejected_commands"]) >= 2, 2.5, "rejected_commands in diagnostics")
    except AssertionError:
        raise AssertionError(f"{Probe.values(probe.diag[-1][1]) if probe.diag else 'no diagnostics'}\n{driver.log()}") from None

    # reset refuses honestly.
    answer = probe.call(probe.reset, Reset.Request(state=[1.0, 0.0]))
    assert not answer.success and "teleported" in answer.message


def test_host_watchdog_estop_services_and_diagnostics(make_graph, wait_for):
    emu, driver, probe = make_graph("/safety")
    wait_streaming(probe, driver, wait_for)
    probe.answer = lambda m: 3.0
    wait_for(lambda: emu.side.status()["u_applied"] == 3.0, 1.0, "3 V applied")
    time.sleep(0.3)
    probe.answer = None
    time.sleep(0.05)
    last = probe.last_command_ns
    time.sleep(0.35)
    hist = emu.side.history(200)
    # The driver's watchdog: its IMMEDIATE 0 V reaches the device 10 ms before 2 Ts after the
    # last command was published (plus DDS; the upper slack is for a starved host).
    zeros = [s for s in hist["setpoints"] if s["mode"] == 1 and s["v"] == 0.0 and emu.mono_ns(s["t_us"]) > last]
    assert zeros, hist["setpoints"]
    delay = (emu.mono_ns(zeros[0]["t_us"]) - last) / 1e9
    assert 2 * TS - 0.012 <= delay <= 2 * TS + 0.1, delay
    off = [e for e in hist["voltage"] if e["v"] == 0.0 and emu.mono_ns(e["t_us"]) > last]
    assert off and (emu.mono_ns(off[0]["t_us"]) - last) / 1e9 <= 2 * TS + 0.015, hist["voltage"]
    assert probe.latest().u_applied == 0.0

    # E-stop by service: latched, measurements go on, commands refused until cleared.
    probe.answer = lambda m: 1.0
    wait_for(lambda: probe.latest().u_applied == 1.0, 0.5, "1 V applied")
    assert probe.call(probe.estop, Trigger.Request()).success
    wait_for(lambda: emu.side.status()["estop"], 0.3, "the device's e-stop latch")
    n = len(probe.meas)
    time.sleep(0.3)
    assert len(probe.meas) >= n + 4 and probe.latest().u_applied == 0.0
    answer = probe.call(probe.clear_estop, Trigger.Request())
    assert answer.success, answer.message
    wait_for(lambda: probe.latest().u_applied == 1.0, 0.5, "1 V again after the clear")
    probe.answer = None

    # Faults: counted in diagnostics, streaming survives.
    emu.side.garbage(200)
    emu.side.corrupt(2)
    emu.side.drop(3)
    t_fault = time.monotonic_ns()
    time.sleep(2.3)
    reports = [(t, s) for t, s in probe.diag if t > t_fault]
    assert len(reports) >= 2
    periods = [(b - a) / 1e9 for (a, _), (b, _) in zip(reports, reports[1:])]
    assert all(0.7 < p < 1.3 for p in periods), periods
    assert any(s.level == DiagnosticStatus.WARN and "crc errors" in s.message for _, s in reports)
    v = Probe.values(reports[-1][1])
    assert int(v["crc_errors"]) >= 2 and int(v["lost_frames"]) >= 5 and int(v["garbage_bytes"]) >= 200
    assert v["lifecycle"] == "active" and v["state"] == "streaming"
    assert int(v["host_watchdog_trips"]) >= 1 and int(v["estop_trips"]) == 1
    # Sampling instant to publish: ~1 ms typical. The tail is whatever else runs on the
    # host (hundreds of ms seen on this shared 2-core machine), so only the median is bounded.
    assert 0.0 < float(v["latency_p50_ms"]) < 10.0
    assert float(v["latency_p50_ms"]) <= float(v["latency_p99_ms"]) <= float(v["latency_max_ms"])
    assert 17.0 < float(v["frame_rate_hz"]) < 22.0
    assert reports[-1][1].level == DiagnosticStatus.OK, reports[-1][1].message
    assert len(probe.steps_since(t_fault)) > 30  # and it kept streaming


def test_disconnect_goes_through_error_publishes_nothing_and_reconnects(make_graph, wait_for):
    emu, driver, probe = make_graph("/unplug", reconnect_period=0.2)
    wait_streaming(probe, driver, wait_for)
    emu.side.disconnect(seconds=1.2)
    t_lost = time.monotonic_ns()
    wait_for(lambda: "errorprocessing" in probe.events, 1.0, "the error transition")
    wait_for(lambda: probe.events[-1] == "unconfigured", 1.0, "unconfigured after the error")
    wait_for(lambda: any(s.level == DiagnosticStatus.ERROR and "device lost" in s.message for t, s in probe.diag if t > t_lost), 2.0, "ERROR in diagnostics")
    wait_for(lambda: os.path.exists(emu.link), 2.0, "the port to come back")
    t_back = time.monotonic_ns()
    assert probe.steps_since(t_lost + 100_000_000) == [] or min(t for t, _ in probe.meas if t > t_lost + 100_000_000) > t_back
    wait_for(lambda: probe.steps_since(t_back), 3.0, "measurements after the reconnect")
    assert probe.steps_since(t_back)[0] < 5  # a new session: steps restart from 0
    wait_for(lambda: probe.events[-1] == "active", 1.0, "the transition event to active")
    wait_for(lambda: probe.diag[-1][1].level == DiagnosticStatus.OK, 2.5, "diagnostics back to OK")
    assert int(Probe.values(probe.diag[-1][1])["disconnects"]) == 1


def test_driver_started_before_the_port_exists_connects_when_it_appears(make_graph, short_tmp, emulator_factory, wait_for):
    port = short_tmp / "late.tty"  # where emulator_factory(name="late") will put its link
    _, driver, probe = make_graph("/late", start_emulator=False, reconnect_period=0.2, port=str(port))
    wait_for(lambda: probe.diag and probe.diag[-1][1].level == DiagnosticStatus.ERROR, 5.0, "ERROR while the port is missing")
    assert "does not exist" in probe.diag[-1][1].message or "cannot open" in probe.diag[-1][1].message
    emu = emulator_factory(name="late")  # its link is the port the driver waits for
    wait_streaming(probe, driver, wait_for, timeout=5.0)
    assert probe.lifecycle() == "active"
    assert emu.side.status()["streaming"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signals_leave_zero_volts_last(make_graph, wait_for, sig):
    emu, driver, probe = make_graph(f"/sig{int(sig)}")
    wait_streaming(probe, driver, wait_for)
    probe.answer = lambda m: 3.0
    wait_for(lambda: emu.side.status()["u_applied"] == 3.0, 1.0, "3 V applied")
    assert driver.stop(sig) == 0, driver.log()
    probe.answer = None
    time.sleep(0.05)
    status = emu.side.status()
    last = emu.side.history(3)["setpoints"][-1]
    assert last["v"] == 0.0 and last["mode"] == 1  # SETPOINT 0 V IMMEDIATE, then STOP
    assert status["u_applied"] == 0.0 and not status["streaming"]


def test_killed_driver_device_watchdog_zeroes_within_two_ts(make_graph, wait_for):
    emu, driver, probe = make_graph("/kill")
    wait_streaming(probe, driver, wait_for)
    probe.answer = lambda m: 3.0
    wait_for(lambda: emu.side.status()["u_applied"] == 3.0, 1.0, "3 V applied")
    driver.stop(signal.SIGKILL)  # nothing can be sent by a killed process
    probe.answer = None
    time.sleep(0.3)
    hist = emu.side.history(50)
    rx = max(s["t_us"] for s in hist["setpoints"])
    zero = [e for e in hist["voltage"] if e["v"] == 0.0 and e["t_us"] > rx - 50_000]
    assert zero and zero[0]["cause"] == "watchdog", hist["voltage"]
    assert 2 * TS - 0.006 < (zero[0]["t_us"] - rx) / 1e6 <= 2 * TS
    assert emu.side.status()["u_applied"] == 0.0


def test_without_autostart_it_waits_for_lifecycle_transitions(make_graph, wait_for):
    emu, driver, probe = make_graph("/manual", autostart=False)
    wait_for(lambda: probe.get_state.wait_for_service(timeout_sec=0.1), 10.0, "the lifecycle services")
    time.sleep(0.5)
    assert probe.lifecycle() == "unconfigured" and probe.meas == []
    assert probe.transition(Transition.TRANSITION_CONFIGURE)
    assert probe.lifecycle() == "inactive" and not emu.side.status()["streaming"]
    assert probe.transition(Transition.TRANSITION_ACTIVATE)
    wait_streaming(probe, driver, wait_for, timeout=2.0)
    probe.answer = lambda m: 2.0
    wait_for(lambda: emu.side.status()["u_applied"] == 2.0, 1.0, "2 V applied")
    probe.answer = None
    assert probe.transition(Transition.TRANSITION_DEACTIVATE)
    status = emu.side.status()
    assert not status["streaming"] and status["u_applied"] == 0.0
    n = len(probe.meas)
    time.sleep(0.3)
    assert len(probe.meas) <= n + 1  # at most one already in flight
    assert probe.transition(Transition.TRANSITION_CLEANUP)
    assert probe.lifecycle() == "unconfigured"
    time.sleep(0.6)
    assert probe.lifecycle() == "unconfigured"  # no autostart: it stays down


def test_invalid_parameters_are_named_at_start(ros_domain_module, module_tmp):
    driver = Driver("/bad", module_tmp, direction=3)
    assert driver.proc.wait(20) == 2
    driver.stop()
    assert "invalid parameters: direction must be +1 or -1, got 3" in driver.log()
