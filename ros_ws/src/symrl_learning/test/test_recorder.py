"""The installed recorder as a process, against a real plant_sim process.

Stopped by SIGINT or SIGTERM mid-recording, the bag must be complete and hold
exactly what the plant published: consecutive steps, the dynamics' samples.
"""

import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import EndOfFile
from mcap.records import Channel as McapChannel
from mcap.records import Message as McapMessage
from mcap.records import Schema as McapSchema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from symrl_msgs.msg import Measurement

from symrl_learning.io import bags as bag_io
from symrl_plants.specs import make_plant

pytestmark = pytest.mark.ros

DEEP_RELIABLE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE
)


def start(exe, *params):
    args = [exe, "--ros-args"]
    for param in params:
        args += ["-p", param]
    return subprocess.Popen(
        args, env=os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def stop(proc, sig=signal.SIGINT, timeout=20):
    """Signal a process (if still running) and collect it: (exit code, output).

    Idempotent, so a ``finally`` can call it again on a process already stopped."""
    if getattr(proc, "result", None) is not None:
        return proc.result
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        proc.result = (proc.returncode, out)
        pytest.fail(f"{proc.args[0]} did not exit within {timeout} s of {sig!r}:\n{out}")
    proc.result = (proc.returncode, out)
    return proc.result


class Listener(Node):
    def __init__(self, context):
        super().__init__("test_listener", context=context)
        self.received = []
        self.create_subscription(Measurement, "measurement", self.received.append, DEEP_RELIABLE)


def expected_outputs(plant, last_step):
    """y_0..y_last of the plant from its default state with u = 0 (no command sent)."""
    states = plant.simulate(plant.default_state, np.zeros(last_step))
    return states[:, list(plant.output_index)]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_killed_mid_recording_gives_a_complete_bag(
    rclpy_context, spin_until, installed_exe, tmp_path, sig
):
    hopper = make_plant("hopper")
    bag = tmp_path / "bag"
    plant_exe = installed_exe("symrl_plants", "plant_sim")
    plant = start(plant_exe, "plant:=hopper", "publish_clock:=true")
    recorder = start(
        installed_exe("symrl_learning", "recorder"),
        f"output:={bag}",
        "topics:=[measurement, command, /clock]",
        "custom_data:=[plant=hopper, protocol=free_run]",
    )
    listener = Listener(rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(listener)
    try:
        # The recorder's subscription and ours, then about 1.5 s of data at 500 Hz.
        assert spin_until(executor, lambda: listener.count_subscribers("/measurement") >= 2, 20.0)
        n0 = len(listener.received)
        assert spin_until(executor, lambda: len(listener.received) >= n0 + 750, 20.0)
        rc, out = stop(recorder, sig)
        assert rc == 0, out
        spin_until(executor, lambda: False, 0.3)  # the listener catches up on the tail
    finally:
        stop(recorder, signal.SIGKILL)
        rc_plant, plant_out = stop(plant)
        executor.shutdown()
    assert rc_plant == 0, plant_out

    m = bag_io.read_measurements(bag)
    assert m.names == tuple(hopper.output_names)
    assert len(m) >= 600
    assert np.all(np.diff(m.step.astype(np.int64)) == 1), "steps not consecutive: a message was lost"
    np.testing.assert_array_equal(m.y, expected_outputs(hopper, int(m.step[-1]))[m.step])
    np.testing.assert_array_equal(m.u_applied, 0.0)
    # What the test's own subscriber got for the same steps: the same samples and stamps.
    heard = {msg.step: msg for msg in listener.received}
    common = [i for i, k in enumerate(m.step) if int(k) in heard]
    assert len(common) >= 500  # the listener heard 750 while both were up
    same = [heard[int(m.step[i])] for i in common]
    np.testing.assert_array_equal(m.y[common], [msg.y for msg in same])
    stamps = [msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9 for msg in same]
    np.testing.assert_array_equal(m.stamp[common], stamps)
    assert np.all(np.diff(m.t_recv) >= 0)
    assert f"/measurement: {len(m)}" in out

    assert bag_io.read_custom_data(bag) == {"plant": "hopper", "protocol": "free_run"}
    info = bag_io.read_metadata(bag)
    topics = {
        t["topic_metadata"]["name"]: t["topic_metadata"] for t in info["topics_with_message_count"]
    }
    assert set(topics) == {"/measurement", "/clock"}  # nobody published /command
    (offered,) = topics["/measurement"]["offered_qos_profiles"]  # the plant's publisher
    assert offered["reliability"] == "reliable" and offered["durability"] == "volatile"

    # /clock's type came from the graph; its samples are the sim time k * Ts.
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/clock"]
        assert [c.msgtype for c in conns] == ["rosgraph_msgs/msg/Clock"]
        clock = [
            reader.deserialize(d, c.msgtype).clock
            for c, _, d in reader.messages(connections=conns)
        ]
    ticks = np.array([c.sec + c.nanosec * 1e-9 for c in clock]) / hopper.ts
    assert len(ticks) >= 300
    np.testing.assert_allclose(np.diff(ticks), 1.0, atol=1e-6)


def test_sigkill_leaves_an_incomplete_bag_with_the_flushed_messages(
    rclpy_context, spin_until, installed_exe, tmp_path
):
    """No clean close: no metadata.yaml (never looks finished), but what was
    received up to the last flush is on disk and decodes from the stream."""
    bag = tmp_path / "bag"
    plant = start(installed_exe("symrl_plants", "plant_sim"), "plant:=hopper")
    recorder = start(
        installed_exe("symrl_learning", "recorder"), f"output:={bag}", "flush_period:=0.2",
        "custom_data:=[plant=hopper]",
    )
    listener = Listener(rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(listener)
    try:
        assert spin_until(executor, lambda: listener.count_subscribers("/measurement") >= 2, 20.0)
        n0 = len(listener.received)
        assert spin_until(executor, lambda: len(listener.received) >= n0 + 500, 20.0)
        stop(recorder, signal.SIGKILL)
    finally:
        stop(recorder, signal.SIGKILL)
        stop(plant)
        executor.shutdown()
    with pytest.raises(bag_io.BagError, match="incomplete"):
        bag_io.read_measurements(bag)
    decoders, steps = {}, []
    with open(bag / "bag.mcap", "rb") as stream:
        try:
            for record in StreamReader(stream).records:
                if isinstance(record, McapSchema):
                    decoders[record.id] = DecoderFactory().decoder_for("cdr", record)
                elif isinstance(record, McapChannel):
                    decoders[("channel", record.id)] = decoders[record.schema_id]
                elif isinstance(record, McapMessage):
                    steps.append(decoders[("channel", record.channel_id)](record.data).step)
        except EndOfFile:  # the file simply stops: no summary, no footer
            pass
    assert len(steps) >= 300  # ~1 s at 500 Hz; the last <= 0.2 s may be missing
    assert np.all(np.diff(steps) == 1)
    # recover: the same messages, as a complete bag with the custom data; the original untouched.
    res = subprocess.run([installed_exe("symrl_learning", "recover"), str(bag), "--out", str(tmp_path / "fixed")],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    fixed = bag_io.read_measurements(tmp_path / "fixed")
    assert fixed.step.tolist() == steps
    custom = bag_io.read_custom_data(tmp_path / "fixed")
    assert custom["plant"] == "hopper" and custom["recovered_messages"] == str(len(steps))
    assert not (bag / "metadata.yaml").exists()
    again = subprocess.run([installed_exe("symrl_learning", "recover"), str(tmp_path / "fixed"), "--out",
                            str(tmp_path / "again")], capture_output=True, text=True, timeout=60)
    assert again.returncode == 2 and "not an incomplete bag" in again.stderr
    # learn takes the incomplete bag as it is, recovering it with a warning that names the count.
    cfg = Path(__file__).resolve().parents[1] / "config" / "learn_hopper.yaml"
    learnt = subprocess.run([installed_exe("symrl_learning", "learn"), str(bag), "--config", str(cfg), "--preset", "tiny",
                             "--jobs", "1", "--out", str(tmp_path / "learn")], capture_output=True, text=True,
                            timeout=300)
    assert f"is incomplete (its recorder did not close it): recovered {len(steps)} messages" in learnt.stderr
    assert f"{len(steps) - 2} NARX rows from 1 bag(s)" in learnt.stderr  # every recovered sample learnt from
    # About 1 s of real-time data at the tiny preset: the run is as the timing gave it, and on some runs
    # value iteration finds nothing better than V_0 (seen once in a clean-clone suite on a loaded machine).
    # That is the data, not the bag; any other error is a failure.
    assert learnt.returncode == 0 or (learnt.returncode == 2 and "value iteration found nothing better"
                                      in learnt.stderr), learnt.stderr[-2000:]


def test_lockstep_plant_waits_for_the_recorder(rclpy_context, spin_until, installed_exe, tmp_path):
    """Subscribed at start: the plant counts it, and the bag begins at step 0.

    The test watches /clock, not /measurement, so the recorder is the only
    measurement subscriber the plant can be waiting for."""
    arm = make_plant("arm")
    bag = tmp_path / "bag"
    recorder = start(installed_exe("symrl_learning", "recorder"), f"output:={bag}")
    plant = start(
        installed_exe("symrl_plants", "plant_sim"),
        "plant:=arm", "mode:=lockstep", "lockstep_timeout:=0.02", "wait_for_subscribers:=1",
        "publish_clock:=true",
    )
    node = Node("test_clock_watch", context=rclpy_context)
    ticks = []
    node.create_subscription(Clock, "/clock", ticks.append, DEEP_RELIABLE)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    try:
        assert spin_until(executor, lambda: len(ticks) >= 30, 30.0), "the plant never started"
        rc, out = stop(recorder)
    finally:
        stop(recorder, signal.SIGKILL)
        stop(plant)
        executor.shutdown()
    assert rc == 0, out
    m = bag_io.read_measurements(bag)
    assert len(m) >= 30 and m.step[0] == 0
    assert np.array_equal(m.step, np.arange(len(m)))
    np.testing.assert_array_equal(m.y, expected_outputs(arm, len(m) - 1))


def test_explicit_type_and_1000_messages_per_second(
    rclpy_context, spin_until, installed_exe, tmp_path
):
    """A topic nobody advertises yet, typed by parameter; 3000 messages at 1 kHz, none lost."""
    bag = tmp_path / "fast"
    recorder = start(
        installed_exe("symrl_learning", "recorder"),
        f"output:={bag}",
        "topics:=[fast]",
        "types:=[fast=symrl_msgs/msg/Measurement]",
    )
    node = Node("test_fast_publisher", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    n, burst = 3000, 10
    try:
        assert spin_until(executor, lambda: node.count_subscribers("/fast") >= 1, 20.0)
        pub = node.create_publisher(Measurement, "fast", DEEP_RELIABLE)
        assert spin_until(executor, lambda: pub.get_subscription_count() >= 1, 10.0)
        t0 = time.monotonic()
        for k in range(n):
            pub.publish(Measurement(step=k, names=["a", "b"], y=[k * 0.5, -k * 1.0], u_applied=0.1))
            if k % burst == burst - 1:  # paced at 1000 msg/s, in bursts of 10
                time.sleep(max(0.0, t0 + (k + 1) / 1000.0 - time.monotonic()))
        rate = n / (time.monotonic() - t0)
        spin_until(executor, lambda: False, 0.5)
        rc, out = stop(recorder)
    finally:
        stop(recorder, signal.SIGKILL)
        executor.shutdown()
    assert rc == 0, out
    m = bag_io.read_measurements(bag, "/fast")
    print(f"\npublished {n} at {rate:.0f} msg/s; recorded {len(m)}, lost {n - len(m)}")
    assert np.array_equal(m.step, np.arange(n))
    np.testing.assert_array_equal(m.y[:, 0], np.arange(n) * 0.5)


def test_refusals_exit_non_zero_with_the_reason(installed_exe, ros_domain, tmp_path):
    exe = installed_exe("symrl_learning", "recorder")
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "keep").write_text("mine")
    procs = [
        start(exe, f"output:={taken}"),
        start(exe),  # no output at all
        start(exe, f"output:={tmp_path / 'x'}", "custom_data:=[plant]"),
    ]
    for p in procs:  # each exits by itself
        p.wait(timeout=30)
    (rc1, out1), (rc2, out2), (rc3, out3) = [stop(p) for p in procs]
    assert rc1 == 1 and f"bag {taken}: output exists already" in out1
    assert (taken / "keep").read_text() == "mine" and sorted(os.listdir(taken)) == ["keep"]
    assert rc2 == 1 and "parameter output" in out2 and "required" in out2
    assert rc3 == 1 and "custom_data" in out3 and "'plant'" in out3
    assert not (tmp_path / "x").exists()
