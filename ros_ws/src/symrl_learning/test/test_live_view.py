"""The live view: a real WebSocket client, speaking Foxglove's protocol, hears a 20 Hz loop.

The live_view executable runs as it would beside a plant; an in-test node publishes a known
loop (measurement, command, diagnostics) at 20 Hz over real topics, an online.jsonl grows
beside it, and the client subscribes to every channel and decodes each binary messageData
frame (opcode 1, subscription id u32 LE, log time u64 LE, then the JSON payload).
"""

import asyncio
import json
import math
import re
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from symrl_msgs.msg import Command, Measurement
from websockets.asyncio.client import connect

from symrl_common.processes import NodeGroup, ros_args
from symrl_common.qos import COMMAND_QOS, MEASUREMENT_PUB_QOS
from symrl_learning.io import live_json

# serial (pytest.ini): judged by real-time timing, so scripts/test.sh runs it alone, not beside a second worker.
pytestmark = pytest.mark.serial

RATE_HZ = 20.0
STEPS = 200  # 10 s at 20 Hz: 99 % leaves 2 samples to lose
NAN_STEP = 50  # its y is NaN: served as null
SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk 0.30.3 accepts (it refuses foxglove.websocket.v1)
PACKAGE = Path(__file__).resolve().parents[1]


def alpha(k):
    return math.nan if k == NAN_STEP else 0.5 * math.sin(0.1 * k)


def stamp(k):
    return 1000 + k // 20, (k % 20) * 50_000_000


def measurement(k, frame_id=""):
    msg = Measurement(step=k, names=["alpha"], y=[alpha(k)], u_applied=0.25 * (k % 7))
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp(k)
    msg.header.frame_id = frame_id
    return msg


def diagnostic(k):
    """The policy node's kind of status; header.stamp.sec = k tells the test which."""
    values = {"compute_p99_ms": f"{0.01 * k:.4f}", "value_estimate": "nan", "policy_file": "/p/policy.json"}
    status = DiagnosticStatus(level=DiagnosticStatus.WARN, name="policy: policy", message="running",
                              hardware_id="arm", values=[KeyValue(key=a, value=b) for a, b in values.items()])
    arr = DiagnosticArray(status=[status])
    arr.header.stamp.sec = k
    return arr


class Loop(Node):
    """Publishes what a plant and a policy node would: measurements, commands, diagnostics."""

    def __init__(self, context):
        super().__init__("loop", context=context)
        self.meas = self.create_publisher(Measurement, "measurement", MEASUREMENT_PUB_QOS)
        self.cmd = self.create_publisher(Command, "command", COMMAND_QOS)
        self.diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)

    def matched(self) -> bool:
        return all(p.get_subscription_count() > 0 for p in (self.meas, self.cmd, self.diag))

    def step(self, k) -> None:
        self.meas.publish(measurement(k))
        self.cmd.publish(Command(step=k, u=float(k % 11 - 5), action_index=k % 11, source="policy"))
        if k % 20 == 0:
            self.diag.publish(diagnostic(k))


def start_live_view(group, installed_exe, **params):
    """The live_view process and the port it logged it listens on."""
    node = group.start("live_view", [installed_exe("symrl_learning", "live_view"), *ros_args(port=0, **params)])
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        group.check()
        found = re.search(r"ws://127\.0\.0\.1:(\d+)", node.log_path.read_text())
        if found:
            return node, int(found.group(1))
        time.sleep(0.05)
    pytest.fail(f"live_view logged no address within 20 s:\n{group.tail(node)}")


def frame(data: bytes):
    """(subscription id, log time ns, decoded JSON) of a messageData frame."""
    assert data[0] == 1, f"binary opcode {data[0]}, not messageData"
    sub, log_time = struct.unpack_from("<IQ", data, 1)
    return sub, log_time, json.loads(data[13:])


def append(path, text):
    with open(path, "a", encoding="utf-8") as f:
        f.write(text)


async def run_client(port, loop_node, history):
    async with connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        info = json.loads(await ws.recv())
        assert info["op"] == "serverInfo" and info["name"] == "symrl live_view"
        channels = {}
        while len(channels) < 4:
            msg = json.loads(await asyncio.wait_for(ws.recv(), 10.0))
            if msg["op"] == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        topics = sorted(channels)
        # Several of the live view's polls of online.jsonl go by with no client subscribed: its first
        # line must still reach the first subscriber.
        await asyncio.sleep(0.5)
        ids = {i: t for i, t in enumerate(topics, start=1)}
        subscriptions = [{"id": i, "channelId": channels[t]["id"]} for i, t in ids.items()]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
        got = {t: [] for t in topics}

        async def receive():
            async for data in ws:
                if isinstance(data, bytes):
                    sub, log_time, doc = frame(data)
                    got[ids[sub]].append((log_time, doc))

        receiver = asyncio.create_task(receive())
        # Primes until one comes back: the subscription (all four at once) is in effect.
        deadline = time.monotonic() + 10.0
        while not any(d["header"]["frame_id"] == "prime" for _, d in got["/measurement"]):
            assert time.monotonic() < deadline, "no measurement came back within 10 s of subscribing"
            if receiver.done():
                receiver.result()  # its error
            loop_node.meas.publish(measurement(0, frame_id="prime"))
            await asyncio.sleep(0.1)
        start_ns = time.time_ns()
        t0 = time.monotonic()
        for k in range(STEPS):
            await asyncio.sleep(max(0.0, t0 + k / RATE_HZ - time.monotonic()))
            loop_node.step(k)
            if k == 60:
                append(history, '{"batch": 2, "decision": "ref')  # a line half written...
            elif k == 70:
                append(history, 'used", "why": "held-out error"}\nnot json\n{"batch": 3, "decision": "error"}\n')
        wall_s = time.monotonic() - t0
        # Until nothing more comes for 1 s (what is still on its way).
        count = -1
        while count != sum(map(len, got.values())):
            count = sum(map(len, got.values()))
            await asyncio.sleep(1.0)
        end_ns = time.time_ns()
        if receiver.done():
            receiver.result()  # a frame it could not decode
        receiver.cancel()
        return channels, got, wall_s, (start_ns, end_ns)


def test_a_websocket_client_hears_at_least_99_percent_of_a_20_hz_run(rclpy_context, installed_exe, tmp_path):
    history = tmp_path / "online.jsonl"
    history.write_text('{"batch": 1, "decision": "swapped", "candidate_reward": -1.5, "current_reward": -2.0}\n')
    loop_node = Loop(rclpy_context)
    with NodeGroup(tmp_path) as group:
        view, port = start_live_view(group, installed_exe, online_history=str(history), online_poll_period=0.1)
        deadline = time.monotonic() + 10.0
        while not loop_node.matched() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert loop_node.matched(), "live_view did not subscribe to measurement, command and /diagnostics"
        channels, got, wall_s, (start_ns, end_ns) = asyncio.run(run_client(port, loop_node, history))
        group.check()
        assert group.stop(view) == 0, group.tail(view)
    log = view.log_path.read_text()
    loop_node.destroy_node()

    # Each channel: JSON with the schema live_json writes, under its ROS type's name.
    schemas = {"/measurement": live_json.MEASUREMENT_SCHEMA, "/command": live_json.COMMAND_SCHEMA,
               "/diagnostics": live_json.DIAGNOSTICS_SCHEMA, "/online": live_json.ONLINE_SCHEMA}
    assert sorted(channels) == sorted(schemas)
    for topic, schema in schemas.items():
        c = channels[topic]
        assert (c["encoding"], c["schemaEncoding"], c["schemaName"]) == ("json", "jsonschema", schema["title"])
        assert json.loads(c["schema"]) == schema
        for _, doc in got[topic]:
            assert set(schema["required"]) <= set(doc), (topic, doc)

    # Measurements: at least 99 %, in order, none twice, each as published.
    run = [(t, d) for t, d in got["/measurement"] if d["header"]["frame_id"] != "prime"]
    steps = [d["step"] for _, d in run]
    fraction = len(steps) / STEPS
    print(f"\nlive view: {len(steps)}/{STEPS} measurements delivered ({100 * fraction:.1f} %) "
          f"of a {RATE_HZ:.0f} Hz run of {wall_s:.2f} s")
    assert fraction >= 0.99, f"delivered {len(steps)} of {STEPS}; missing {sorted(set(range(STEPS)) - set(steps))}"
    assert steps == sorted(set(steps)) and set(steps) <= set(range(STEPS))
    for log_time, d in run:
        k = d["step"]
        sec, nsec = stamp(k)
        y = None if k == NAN_STEP else alpha(k)
        assert d == {"header": {"stamp": {"sec": sec, "nsec": nsec}, "frame_id": ""}, "step": k,
                     "names": ["alpha"], "y": [y], "outputs": {"alpha": y}, "u_applied": 0.25 * (k % 7)}
        assert start_ns <= log_time <= end_ns  # when the live view heard it

    # Commands and diagnostics decode to what was published.
    commands = [d for _, d in got["/command"]]
    assert len(commands) >= 0.99 * STEPS
    for d in commands:
        k = d["step"]
        assert (d["u"], d["action_index"], d["source"]) == (float(k % 11 - 5), k % 11, "policy")
    diags = [d for _, d in got["/diagnostics"]]
    assert len(diags) >= STEPS // 20 - 1
    for d in diags:
        (s,) = d["status"]
        assert (s["level"], s["name"], s["hardware_id"]) == (1, "policy: policy", "arm")
        assert s["values"][2] == {"key": "policy_file", "value": "/p/policy.json"}
        # Only the finite numbers, by key: not "nan", not a path.
        assert s["numbers"] == {"compute_p99_ms": float(f"{0.01 * d['header']['stamp']['sec']:.4f}")}

    # The online learner's decisions: the one written before any client, the half-written one once
    # whole, the malformed line skipped (and logged with its file and line), each exactly once.
    online = [d for _, d in got["/online"]]
    assert [(d["line"], d["batch"], d["decision"], d["swapped"]) for d in online] == [
        (1, 1, "swapped", 1), (2, 2, "refused", 0), (4, 3, "error", 0)]
    assert online[0]["candidate_reward"] == -1.5
    assert f"{history}: line 3:" in log


def test_a_taken_port_exits_2_naming_it(ros_domain, installed_exe, tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with NodeGroup(tmp_path) as group:
            node = group.start("live_view", [installed_exe("symrl_learning", "live_view"), *ros_args(port=port)])
            assert node.proc.wait(timeout=20) == 2
    log = node.log_path.read_text()
    assert f"live_view: parameters host, port: cannot listen on 127.0.0.1:{port}" in log
    assert "Address already in use" in log


def test_without_foxglove_it_exits_2_naming_the_package():
    # The package made unimportable in this process only (an entry of None in sys.modules).
    code = "import sys; sys.modules['foxglove'] = None\nfrom symrl_learning.nodes.live_view import main\nmain()"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert "foxglove-sdk" in done.stderr and "pip install" in done.stderr


def plot_series(node):
    """Every Plot series' message path in a layout."""
    if isinstance(node, dict):
        if node.get("panelType") == "Plot":
            yield from (p["value"] for p in node["config"]["paths"])
        for v in node.values():
            yield from plot_series(v)
    elif isinstance(node, list):
        for v in node:
            yield from plot_series(v)


def test_the_shipped_layout_is_the_generated_one(installed_exe):
    shipped = PACKAGE / "config" / "foxglove_layout.json"
    assert shipped.read_text() == live_json.layout_text()
    installed = Path(installed_exe("symrl_learning", "live_view")).parents[2] / "share/symrl_learning/config"
    assert (installed / "foxglove_layout.json").read_text() == shipped.read_text()
    # Every plotted series reads a field of a channel the live view serves.
    schemas = {"/measurement": live_json.MEASUREMENT_SCHEMA, "/command": live_json.COMMAND_SCHEMA,
               "/diagnostics": live_json.DIAGNOSTICS_SCHEMA, "/online": live_json.ONLINE_SCHEMA}
    series = list(plot_series(json.loads(shipped.read_text())))
    assert len(series) == 12
    for path in series:
        topic, first = re.match(r"(/\w+)\.(\w+)", path).groups()
        assert first in schemas[topic]["properties"], path


def test_jsonl_tail_reads_complete_lines_once_and_starts_over_on_a_new_file(tmp_path):
    path = tmp_path / "online.jsonl"
    tail = live_json.JsonlTail(str(path))
    assert tail.poll() == []  # not written yet
    path.write_text('{"a": 1}\n{"a": ')
    assert tail.poll() == [(1, {"a": 1})]
    append(path, '2}\n{"a": NaN}\n[3]\n')
    assert tail.poll() == [(2, {"a": 2})]
    assert len(tail.errors) == 2 and tail.errors[0].startswith(f"{path}: line 3: ")
    assert "NaN" in tail.errors[0] and "line 4: not a JSON object" in tail.errors[1]
    assert tail.poll() == []
    replaced = tmp_path / "other.jsonl"
    replaced.write_text('{"b": 1}\n')
    replaced.replace(path)  # another run into the same path
    assert tail.poll() == [(1, {"b": 1})]
