"""Fixtures of the pendulum driver tests: emulator processes on real ptys, polling.
(ROS domains of their own: the repository's conftest.py, ``ros_domain_module``.)

The repository runs pytest with --import-mode=importlib, so test modules cannot
import helpers from here: everything they use is a fixture.
"""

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
