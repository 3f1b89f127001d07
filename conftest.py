"""Fixtures shared by every test suite of the repository.

ROS isolation: each test that builds a ROS graph gets a ROS_DOMAIN_ID no other
process on this machine holds (an flock'ed file per domain), with discovery
kept on localhost, so concurrent test runs never hear each other.

Markers (pytest.ini): a test that claims a ROS domain (ros_domain, ros_domain_module, or
rclpy_context, which takes ros_domain) is marked ``ros`` here, whatever its module's marks:
``scripts/test.sh --fast`` (``-m "not ros and not slow"``) leaves it out.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
import time

import pytest

DOMAIN_RANGE = range(10, 60)
# A domain just released may still have its participants in other processes'
# discovery caches (DDS leases last seconds); reuse it only after a pause.
COOLDOWN_S = 30.0
_LOCK_DIR = os.path.join(tempfile.gettempdir(), "symrl-ros-domains")


ROS_FIXTURES = frozenset({"ros_domain", "ros_domain_module"})


def pytest_collection_modifyitems(items):
    """Mark ``ros`` every test whose fixtures (with theirs) claim a ROS domain."""
    for item in items:
        if ROS_FIXTURES.intersection(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.ros)


def _claim_domain():
    """(domain, fd): a domain no other process holds, the least recently used one."""
    os.makedirs(_LOCK_DIR, exist_ok=True)
    free = []
    for domain in DOMAIN_RANGE:
        fd = os.open(os.path.join(_LOCK_DIR, f"{domain}.lock"), os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        try:
            released = float(os.pread(fd, 64, 0).decode() or 0.0)
        except ValueError:
            released = 0.0
        free.append((released, domain, fd))
        if time.time() - released > COOLDOWN_S:
            break  # cool enough: take it
    if not free:
        raise RuntimeError(f"no free ROS domain in {DOMAIN_RANGE} (locks in {_LOCK_DIR})")
    free.sort()
    _, domain, fd = free[0]
    for _, _, other in free[1:]:
        os.close(other)
    return domain, fd


def _release_domain(fd):
    os.ftruncate(fd, 0)
    os.pwrite(fd, repr(time.time()).encode(), 0)
    os.close(fd)


@pytest.fixture
def ros_domain(monkeypatch):
    """A ROS_DOMAIN_ID of this test's own, exported for subprocesses too."""
    domain, fd = _claim_domain()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        yield domain
    finally:
        _release_domain(fd)


@pytest.fixture(scope="module")
def ros_domain_module():
    """Like ros_domain, for a module whose tests share one ROS graph or one run."""
    domain, fd = _claim_domain()
    saved = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    try:
        yield domain
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        _release_domain(fd)


@pytest.fixture
def rclpy_context(ros_domain):
    """An initialised rclpy context on the test's own domain, shut down after."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=ros_domain)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def spin_until():
    """spin_until(executor, predicate, timeout_s): spin until predicate() holds.

    Returns True when it held, False on timeout."""
    import time

    def _spin(executor, predicate, timeout_s=10.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            executor.spin_once(timeout_sec=0.01)
        return predicate()

    return _spin


@pytest.fixture
def installed_exe():
    """installed_exe(pkg, name): path of a node installed by colcon (what ros2 run runs)."""
    from symrl_common.processes import executable

    def _exe(pkg, name):
        try:
            return executable(pkg, name)
        except FileNotFoundError as err:
            pytest.fail(str(err))

    return _exe


@pytest.fixture(scope="session")
def simulated_bag():
    """simulated_bag(path, plant, protocol_yaml, seed): a protocol run written as the recorder writes it.

    The plant's simulation model (symrl_plants) plays the protocol in lockstep,
    without a ROS graph: the bag holds the Measurement messages plant_sim would
    publish (step since the reset, outputs, u_applied), CDR-serialized by rclpy.
    """
    def make(path, plant_name, protocol, seed):
        from rclpy.serialization import serialize_message
        from symrl_msgs.msg import Measurement

        from symrl_learning.io.bags import BagWriter, make_qos
        from symrl_learning.io.excitation_protocol import load_protocol
        from symrl_plants.specs import make_plant

        plant = make_plant(plant_name)
        proto = load_protocol(protocol, seed)
        t_ns = 0
        with BagWriter(path, {"plant": plant_name, "protocol": proto.name}) as bag:
            bag.add_topic("/measurement", "symrl_msgs/msg/Measurement", offered_qos=[make_qos(depth=1000)])
            for ep in proto.episodes:
                x = plant.default_state if ep.reset in (None, "default") else ep.reset
                x = plant.check_state(x)
                history, u_applied = [], 0.0
                for k in range(ep.steps + 1):
                    y = plant.output(x)
                    history.append(y)
                    msg = Measurement(step=k, names=list(plant.output_names), y=[float(v) for v in y],
                                      u_applied=u_applied)
                    bag.write("/measurement", t_ns, serialize_message(msg))
                    t_ns += int(plant.ts * 1e9)
                    if k == ep.steps:
                        break
                    u_applied = plant.saturate(ep.input_for(k, plant.output_names, history))
                    x = plant.step(x, u_applied)
        return path

    return make
