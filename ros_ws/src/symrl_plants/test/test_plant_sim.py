"""plant_sim over real topics: lockstep exactness, reset, refusals, realtime rate."""

import math
import os
import signal
import subprocess

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from symrl_msgs.msg import Command, Measurement
from symrl_msgs.srv import Reset

from symrl_common.qos import COMMAND_QOS, MEASUREMENT_SUB_QOS
from symrl_plants.plant_sim import PlantSim
from symrl_plants.specs import make_plant, spec_of

pytestmark = pytest.mark.ros


class Controller(Node):
    """Answers each Measurement with the next input of a fixed sequence."""

    def __init__(self, context, inputs):
        super().__init__("test_controller", context=context)
        self.inputs = list(inputs)
        self.received = []
        self.pub = self.create_publisher(Command, "command", COMMAND_QOS)
        self.sub = self.create_subscription(Measurement, "measurement", self.on_meas, MEASUREMENT_SUB_QOS)
        self.reset_client = self.create_client(Reset, "reset")

    def on_meas(self, msg):
        self.received.append(msg)
        if msg.step < len(self.inputs):
            self.pub.publish(Command(step=msg.step, u=float(self.inputs[msg.step]), action_index=-1))


def make_sim(context, **params):
    overrides = [Parameter(name, value=value) for name, value in params.items()]
    return PlantSim(context=context, parameter_overrides=overrides)


def graph(context, sim, controller):
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(sim)
    executor.add_node(controller)
    return executor


@pytest.mark.parametrize("plant_name,n_steps", [("arm", 60), ("hopper", 300), ("cartpole", 100)])
def test_lockstep_matches_pure_dynamics_exactly(rclpy_context, spin_until, plant_name, n_steps):
    plant = make_plant(plant_name)
    rng = np.random.default_rng(3)
    inputs = rng.choice(spec_of(plant_name).actions, n_steps)
    sim = make_sim(rclpy_context, plant=plant_name, mode="lockstep")
    ctl = Controller(rclpy_context, inputs)
    executor = graph(rclpy_context, sim, ctl)
    assert spin_until(executor, lambda: len(ctl.received) > n_steps, 30.0)
    expected = plant.simulate(plant.default_state, inputs)
    got = np.array([m.y for m in ctl.received[: n_steps + 1]])
    assert [m.step for m in ctl.received[: n_steps + 1]] == list(range(n_steps + 1))
    assert list(ctl.received[0].names) == list(plant.output_names)
    np.testing.assert_array_equal(got, expected[:, list(plant.output_index)])
    applied = [m.u_applied for m in ctl.received[1 : n_steps + 1]]
    np.testing.assert_array_equal(applied, inputs)
    executor.shutdown()


def call(executor, spin_until, client, state):
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(Reset.Request(state=list(state)))
    assert spin_until(executor, future.done, 5.0)
    return future.result()


def test_reset_and_refusals(rclpy_context, spin_until):
    arm = make_plant("arm")
    sim = make_sim(rclpy_context, plant="arm", mode="lockstep")
    # Commands: clipped (9 V -> 5 V), then NaN and inf (refused: keep 5 V), then 1 V.
    ctl = Controller(rclpy_context, [9.0, math.nan, math.inf, 1.0])
    executor = graph(rclpy_context, sim, ctl)
    assert spin_until(executor, lambda: len(ctl.received) >= 5, 10.0)
    assert [m.u_applied for m in ctl.received[1:5]] == [5.0, 5.0, 5.0, 1.0]
    expected = arm.simulate(arm.default_state, [5.0, 5.0, 5.0, 1.0])[:, 0]
    np.testing.assert_array_equal([m.y[0] for m in ctl.received[:5]], expected)
    assert sim.refused == 2

    for bad, why in (([1.0, 2.0, 3.0], "2 entries"), ([math.nan, 0.0], "finite")):
        res = call(executor, spin_until, ctl.reset_client, bad)
        assert not res.success and why in res.message

    ctl.received.clear()
    res = call(executor, spin_until, ctl.reset_client, [1.0, -2.0])
    assert res.success, res.message
    assert spin_until(executor, lambda: len(ctl.received) >= 4, 10.0)
    first = ctl.received[0]
    assert first.step == 0 and first.y[0] == 1.0 and first.u_applied == 0.0
    # The controller answers step 0 again with its first input (9 V -> 5 V).
    np.testing.assert_array_equal(
        [m.y[0] for m in ctl.received[:4]], arm.simulate([1.0, -2.0], [5.0, 5.0, 5.0])[:, 0]
    )
    res = call(executor, spin_until, ctl.reset_client, [])  # empty: the default state
    assert res.success
    executor.shutdown()


def test_lockstep_timeout_holds_last_input(rclpy_context, spin_until):
    sim = make_sim(rclpy_context, plant="arm", mode="lockstep", lockstep_timeout=0.05)
    ctl = Controller(rclpy_context, [2.0])  # answers step 0 only
    executor = graph(rclpy_context, sim, ctl)
    assert spin_until(executor, lambda: len(ctl.received) >= 4, 10.0)
    assert [m.u_applied for m in ctl.received[1:4]] == [2.0, 2.0, 2.0]
    executor.shutdown()


def stamp_s(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def window_timing(msgs):
    """The intervals between consecutive stamps: (p50, p99, max), in seconds."""
    dt = np.diff([stamp_s(m) for m in msgs])
    p50, p99 = np.percentile(dt, [50, 99])
    return p50, p99, dt.max()


# A window meets the timer's contract when its median interval is Ts and its tail stays within
# 30 ms of it. This shared machine stalls every process now and then (CI saw 366 ms with the host
# busy), so a window that misses is followed by a fresh one, up to WINDOWS in all; a timer at the
# wrong period, or one that drifts, misses in every window.
WINDOWS = 3


@pytest.mark.parametrize("plant_name,duration_s", [("arm", 4.0), ("hopper", 3.0)])
def test_realtime_publishes_at_ts(rclpy_context, spin_until, installed_exe, plant_name, duration_s):
    """The real executable, as a process; the period is read off the stamps."""
    ts = make_plant(plant_name).ts
    n = int(duration_s / ts)
    proc = subprocess.Popen(
        [installed_exe("symrl_plants", "plant_sim"), "--ros-args", "-p", f"plant:={plant_name}"],
        env=os.environ.copy(),
    )
    windows = []
    try:
        listener = Controller(rclpy_context, [])
        executor = SingleThreadedExecutor(context=rclpy_context)
        executor.add_node(listener)
        for w in range(1, WINDOWS + 1):
            assert spin_until(executor, lambda: len(listener.received) >= w * n, duration_s + 15.0)
            window = listener.received[(w - 1) * n: w * n]
            assert np.all(np.diff([m.step for m in window]) >= 1)
            windows.append(window_timing(window))
            p50, p99, worst = windows[-1]
            print(f"\n{plant_name} realtime Ts {ts}, window {w}: interval p50 {p50 * 1e3:.3f} ms "
                  f"p99 {p99 * 1e3:.3f} ms max {worst * 1e3:.3f} ms over {n - 1} intervals")
            if p50 == pytest.approx(ts, rel=0.05) and p99 < ts + 0.030:
                break
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
    executor.shutdown()
    p50, p99, _ = windows[-1]
    assert p50 == pytest.approx(ts, rel=0.05), f"median interval off Ts in all {len(windows)} windows: {windows}"
    assert p99 < ts + 0.030, f"tail over Ts + 30 ms in all {len(windows)} windows: {windows}"


def test_physics_overrides_change_the_plant_and_bad_ones_are_refused(rclpy_context, spin_until, installed_exe):
    """A plant that differs from the paper's: -p "physics:=[m=0.066]" (20 % more mass)."""
    heavy = make_plant("arm", m=0.066)
    sim = make_sim(rclpy_context, plant="arm", mode="lockstep", physics=["m=0.066"], initial_state=[1.0, 0.0])
    assert sim.plant.m == 0.066 and sim.plant.physics()["m"] == 0.066
    ctl = Controller(rclpy_context, [1.0, 1.0, 1.0])
    executor = graph(rclpy_context, sim, ctl)
    assert spin_until(executor, lambda: len(ctl.received) >= 4, 10.0)
    got = [m.y[0] for m in ctl.received[:4]]
    np.testing.assert_array_equal(got, heavy.simulate([1.0, 0.0], [1.0, 1.0, 1.0])[:, 0])
    assert got != list(make_plant("arm").simulate([1.0, 0.0], [1.0, 1.0, 1.0])[:, 0])
    executor.shutdown()
    for entry, why in (("mass=1", "is not key=value with a parameter of the arm"), ("m=-0.1", "m must be finite and > 0"),
                       ("c=x", "'x' is not a number")):
        res = subprocess.run([installed_exe("symrl_plants", "plant_sim"), "--ros-args", "-p", f"physics:=['{entry}']"],
                             capture_output=True, text=True, timeout=30)
        assert res.returncode == 2 and why in res.stderr, (entry, res.stderr)
