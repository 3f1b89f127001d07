"""Fixtures of the pendulum driver tests: emulator processes on real ptys, polling,
ROS domains of our own (60-79).

The repository runs pytest with --import-mode=importlib, so test modules cannot
import helpers from here: everything they use is a fixture.
"""

import fcntl
import json
import os
import pathlib
import select
import shutil
import subprocess
import sys
import tempfile
import time

import pytest

from symrl_pendulum_driver.side_channel import SideChannel


class Emulator:
    """An emulator process; `link` is the stable path to open, `side` its side channel."""

    def __init__(self, tmp: pathlib.Path, *args: str, name: str = "emu"):
        self.link = str(tmp / f"{name}.tty")
        self.sock = str(tmp / f"{name}.sock")
        cmd = [sys.executable, "-m", "symrl_pendulum_driver.emulator", "--link", self.link, "--side-channel", self.sock, "--seed", "1", *args]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        ready, _, _ = select.select([self.proc.stdout], [], [], 15.0)
        line = self.proc.stdout.readline() if ready else ""
        if not line:
            self.proc.kill()
            raise RuntimeError(f"emulator did not start: {self.proc.stderr.read()}")
        self.info = json.loads(line)
        assert self.info["event"] == "ready" and os.path.islink(self.link)
        self.side = SideChannel(self.sock)

    def mono_ns(self, emulator_us: int) -> int:
        """An emulator time (history, status) on this host's monotonic clock."""
        return self.side.status()["epoch_monotonic_ns"] + emulator_us * 1000

    def close(self) -> None:
        self.side.close()
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc.stdout.close()
        self.proc.stderr.close()


def _wait_for(predicate, timeout, what, poll=0.01):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@pytest.fixture
def wait_for():
    """wait_for(predicate, timeout, what): poll; fail naming `what` on timeout."""
    return _wait_for


@pytest.fixture(scope="module")
def module_tmp():
    path = pathlib.Path(tempfile.mkdtemp(prefix="pend-"))
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture
def short_tmp():
    # Unix socket paths are limited to 107 bytes; pytest's tmp_path can be longer.
    path = pathlib.Path(tempfile.mkdtemp(prefix="pend-"))
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture
def emulator_factory(short_tmp):
    """emulator_factory(*cli_args, name=...) starts an emulator; all stop after the test."""
    made = []

    def make(*args, name="emu"):
        emu = Emulator(short_tmp, *args, name=name)
        made.append(emu)
        return emu

    yield make
    for emu in made:
        emu.close()


@pytest.fixture
def emulator(emulator_factory):
    return emulator_factory()


DOMAINS = range(60, 80)  # this package's share; other suites use other ranges
_LOCK_DIR = os.path.join(tempfile.gettempdir(), "symrl-ros-domains")


def _claim_domain():
    """A ROS_DOMAIN_ID in 60-79 that no other process holds (flock'ed file)."""
    os.makedirs(_LOCK_DIR, exist_ok=True)
    for domain in DOMAINS:
        fd = os.open(os.path.join(_LOCK_DIR, f"{domain}.lock"), os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return domain, fd
    raise RuntimeError(f"no free ROS domain in {DOMAINS} (locks in {_LOCK_DIR})")


@pytest.fixture(scope="module")
def pendulum_domain():
    """Our own domain, discovery on localhost, exported for the processes a test starts,
    so concurrent runs never hear each other. Module-scoped: a module shares one graph."""
    domain, fd = _claim_domain()
    saved = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    try:
        yield domain
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        os.close(fd)
