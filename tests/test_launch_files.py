"""Every shipped launch file (share/<pkg>/launch/*.launch.yaml) run through the project's runner.

Each installed file must have a case in CASES (a file without one fails): the runner is
started as a process with the case's args, the graph must come up (the nodes it names visible,
commands on the topic it names), then SIGINT must stop the runner (exit 0) and every
node it started. Also: a node that dies takes the graph down with exit 1.
"""

from __future__ import annotations

import json
import os
import re
import select
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pytest
from ament_index_python.packages import get_package_share_directory
from rclpy.node import Node
from symrl_msgs.msg import Command

from symrl_common.processes import executable
from symrl_common.qos import COMMAND_QOS
from symrl_learning.core.narx import split_episodes
from symrl_learning.io.bags import read_measurements
from symrl_learning.io.excitation_protocol import load_protocol
from symrl_learning.pipeline.collect import episode_samples
from symrl_learning.pipeline.data import check_episodes

ROOT = Path(__file__).resolve().parents[1]
INSTALLED = sorted(ROOT.glob("ros_ws/install/*/share/*/launch/*.launch.yaml"))
POLICY = ROOT / "ros_ws/src/symrl_learning/test/data/limit_cycle/current.json"  # an arm policy


def decided(msg: Command) -> bool:
    return msg.action_index >= 0  # the policy chose an action (not its safe input)


@dataclass
class Case:
    args: Callable  # (tmp_path, emulator link) -> name:=value words
    nodes: set  # full names that must be visible
    topic: str | None  # a Command topic whose messages show the graph works
    heard: Callable = lambda msg: True  # a Command that does
    log_says: str = ""  # or a line of the runner's that does
    after: Callable = lambda tmp: None  # checks once the runner has stopped
    needs_emulator: bool = False


def short_protocol() -> Path:
    return Path(get_package_share_directory("symrl_learning")) / "config" / "protocol_arm_short.yaml"


def _bag_complete(tmp: Path) -> None:
    """The recorder closed its bag (SIGINT), with every sample of the protocol."""
    assert (tmp / "bag" / "metadata.yaml").is_file(), "the recorder did not close its bag"
    meas = read_measurements(tmp / "bag")
    episodes = split_episodes(meas.step, meas.y, meas.u_applied, str(tmp / "bag"))
    assert check_episodes(tmp / "bag", episodes, episode_samples(load_protocol(short_protocol()))) is True


CASES = {
    "arm_story.launch.yaml": Case(
        lambda tmp, link: [f"policy:={POLICY}", "namespace:=story"],
        {"/story/plant_sim", "/story/policy"}, "/story/command", decided),
    "arm_record.launch.yaml": Case(
        # In lockstep the protocol is done in a moment, maybe before a probe hears a command: the runner says so.
        lambda tmp, link: [f"output:={tmp / 'bag'}", f"protocol:={short_protocol()}"],
        {"/plant_sim", "/recorder"}, None, log_says="excitation finished (exit 0)", after=_bag_complete),
    "online.launch.yaml": Case(
        lambda tmp, link: [f"policy:={POLICY}", f"out:={tmp / 'online'}", "exploration:=0.0"],
        {"/plant_sim", "/policy", "/online"}, "/command", decided,
        after=lambda tmp: (tmp / "online").is_dir() or pytest.fail("the learner made no output directory")),
    "rig.launch.yaml": Case(
        # The arm policy on the emulated pendulum (same output, Ts and actions); plant:= trusts the file.
        lambda tmp, link: [f"port:={link}", f"policy:={POLICY}", "plant:="],
        {"/pendulum_driver", "/policy"}, "/command", decided, needs_emulator=True),
    "fake_robot.launch.yaml": Case(
        lambda tmp, link: [f"policy:={POLICY}"], {"/fake_robot", "/joint_bridge", "/policy"}, "/command", decided),
    # Your robot is not here: the bridge's own log says it waits for the robot's samples.
    "joint_bridge.launch.yaml": Case(
        lambda tmp, link: [f"policy:={POLICY}", "plant:=arm"], {"/joint_bridge", "/policy"}, None,
        log_says="started policy"),
}


def test_every_launch_file_is_installed_and_has_a_case():
    sources = {(p.parts[-3], p.name) for p in (ROOT / "ros_ws" / "src").glob("*/launch/*.launch.yaml")}
    assert {(p.parts[-3], p.name) for p in INSTALLED} == sources, "run scripts/setup.sh"
    missing = sorted(name for _, name in sources if name not in CASES)
    assert not missing, f"launch files without a case in CASES: {missing}"


class Probe(Node):
    def __init__(self, context, topic):
        super().__init__("probe", context=context)
        self.heard = []
        if topic is not None:
            self.create_subscription(Command, topic, self.heard.append, COMMAND_QOS)

    def full_names(self) -> set:
        return {(ns.rstrip("/") + "/" + name) for name, ns in self.get_node_names_and_namespaces()}


@pytest.fixture
def emulator_link(tmp_path):
    """An emulated rig on a pty (the emulator's --link path), stopped after the test."""
    link = tmp_path / "rig.tty"
    proc = subprocess.Popen([executable("symrl_pendulum_driver", "emulator"), "--link", str(link), "--seed", "1",
                             "--side-channel", str(tmp_path / "rig.sock")],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 15.0)
        assert ready and json.loads(proc.stdout.readline())["event"] == "ready", "the emulator did not start"
        yield str(link)
    finally:
        proc.terminate()
        proc.wait(10)
        proc.stdout.close()


def start_runner(words: list[str], log: Path) -> subprocess.Popen:
    with open(log, "w") as out:
        return subprocess.Popen([executable("symrl_common", "launch"), *words], stdout=out, stderr=subprocess.STDOUT)


def started_pids(log: Path) -> list[int]:
    return [int(p) for p in re.findall(r"started \S+ \(pid (\d+)\)", log.read_text())]


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.mark.parametrize("path", INSTALLED, ids=[p.name for p in INSTALLED])
def test_the_runner_brings_the_graph_up_and_stops_it(path, request, ros_domain, rclpy_context, tmp_path):
    from rclpy.executors import SingleThreadedExecutor

    case = CASES.get(path.name)
    assert case is not None, f"{path}: no case in CASES"
    link = request.getfixturevalue("emulator_link") if case.needs_emulator else None
    log = tmp_path / "runner.log"
    runner = start_runner([path.parts[-3], path.name, *case.args(tmp_path, link), "--log-dir", str(tmp_path / "logs")],
                          log)
    probe = Probe(rclpy_context, case.topic)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(probe)
    try:
        def working() -> bool:
            return case.log_says in log.read_text() if case.topic is None else any(map(case.heard, probe.heard))

        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and runner.poll() is None and not (
                case.nodes <= probe.full_names() and working()):
            ex.spin_once(timeout_sec=0.05)
        assert runner.poll() is None, log.read_text()
        assert case.nodes <= probe.full_names(), (probe.full_names(), log.read_text())
        assert working(), f"nothing telling on {case.topic or 'the runner log'}: {log.read_text()}"
        pids = started_pids(log)
        runner.send_signal(signal.SIGINT)
        assert runner.wait(30) == 0, log.read_text()
    finally:
        ex.shutdown()
        if runner.poll() is None:
            runner.kill()
            runner.wait()
    assert pids and all(gone(pid) for pid in pids), log.read_text()
    case.after(tmp_path)


def test_a_node_that_dies_stops_the_graph_with_exit_1(ros_domain, tmp_path):
    launch_file = tmp_path / "broken.launch.yaml"
    launch_file.write_text(
        "launch:\n"
        "  - node: {pkg: symrl_plants, exec: plant_sim, name: plant_sim}\n"
        "  - node:\n      pkg: symrl_learning\n      exec: policy\n"
        f"      param: [{{name: policy, value: {tmp_path / 'missing.json'}}}]\n")
    log = tmp_path / "runner.log"
    runner = start_runner([str(launch_file), "--log-dir", str(tmp_path / "logs")], log)
    assert runner.wait(30) == 1, log.read_text()
    text = log.read_text()
    assert "policy exited with status" in text and "missing.json" in text, text
    assert all(gone(pid) for pid in started_pids(log)), text


def test_a_bad_launch_file_is_refused_naming_file_and_entry(tmp_path):
    launch_file = tmp_path / "bad.launch.yaml"
    launch_file.write_text("launch:\n  - arg: {name: x, default: '1'}\n  - node: {pkg: symrl_plants, exe: plant_sim}\n")
    res = subprocess.run([executable("symrl_common", "launch"), str(launch_file)], capture_output=True, text=True,
                         timeout=30)
    assert res.returncode == 2 and not res.stdout
    assert f"{launch_file}: launch entry 2 node: exe not supported" in res.stderr, res.stderr
