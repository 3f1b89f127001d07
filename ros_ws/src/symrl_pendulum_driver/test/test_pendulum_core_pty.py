"""DriverCore (the driver without ROS) against the emulator process, over a real pty."""

import math
import os
import threading
import time

import pytest

from symrl_pendulum_driver.core import DriverConfig, DriverCore, DriverError, LinkState

# serial (pytest.ini): judged by real-time timing, so scripts/test.sh runs it alone, not beside a second worker.
pytestmark = pytest.mark.serial

TS = 0.05


class Recorder:
    """Collects samples from the reader thread; answers each with `policy(sample)` if set."""

    def __init__(self):
        self.samples = []
        self.lock = threading.Lock()
        self.lost = []

    def __call__(self, sample):
        with self.lock:
            self.samples.append(sample)

    def steps(self):
        with self.lock:
            return [s.step for s in self.samples]

    def since(self, step):
        with self.lock:
            return [s for s in self.samples if s.step >= step]


def make_core(port, rec=None, **cfg):
    rec = rec or Recorder()
    core = DriverCore(DriverConfig(port=port, **cfg), on_sample=rec, on_lost=rec.lost.append)
    return core, rec


def drive(core, rec, duration, policy):
    """Answer each new sample with policy(step) for `duration` s, like a controller.
    Returns {step: CommandResult}."""
    end = time.monotonic() + duration
    answered = -1
    sent = {}
    while time.monotonic() < end:
        with rec.lock:
            last = rec.samples[-1] if rec.samples else None
        if last is not None and last.step > answered:
            answered = last.step
            sent[last.step] = core.command(policy(last.step), last.step)
        time.sleep(0.002)
    return sent


def latched_per_interval(emulator):
    """{j: the last LATCHED set-point the device received in [t_j, t_j+1)}: the one
    its tick j+1 latches. Times from the emulator's own log."""
    st = emulator.side.status()
    t0, ts_us = st["stream_t0_us"], st["config"]["ts_us"]
    last = {}
    for sp in emulator.side.history(4096)["setpoints"]:
        if sp["mode"] == 0 and sp["t_us"] > t0:
            # A frame read exactly at a tick is handled before that tick: the -1.
            last[(sp["t_us"] - t0 - 1) // ts_us] = sp
    return last


def test_handshake_stream_at_ts_and_commands_act_one_sample_later(emulator, wait_for):
    core, rec = make_core(emulator.link)
    with core:
        info = core.open()
        assert info.name == "symrl-emulator" and info.config.ts_us == 50_000
        core.start()
        sent = drive(core, rec, 1.6, lambda k: float(k % 5 - 2))
        samples = rec.since(0)
        latched = latched_per_interval(emulator)
    steps = [s.step for s in samples]
    assert steps == list(range(len(steps))) and len(steps) >= 28  # ~32 in 1.6 s, none lost
    assert {b.device_us - a.device_us for a, b in zip(samples, samples[1:])} == {50_000}
    gaps = sorted((b.sample_ns - a.sample_ns) / 1e9 for a, b in zip(samples, samples[1:]))
    assert abs(gaps[len(gaps) // 2] - TS) < 0.001  # host-side stamps follow the device clock
    # The device's latch rule, end to end: the last set-point received in interval j is
    # in force over [j+1, j+2) and reported by sample j+2, by value and by SEQ.
    by_step = {s.step: s for s in samples}
    checked = [j for j in latched if j + 2 in by_step]
    assert len(checked) >= 10  # ~30 on a quiet machine; a starved host misses intervals
    for j in checked:
        assert by_step[j + 2].setpoint_seq == latched[j]["seq"], j
        assert by_step[j + 2].u_applied == pytest.approx(latched[j]["v"], abs=1e-6), j
    # A controller that answers at once is in time for the next tick: its answer to
    # sample k is applied over [k+1, k+2) (most of the time on a loaded machine).
    on_time = [k for k, r in sent.items() if r.accepted and latched.get(k, {}).get("seq") == r.seq]
    assert len(on_time) >= 0.5 * len(sent), (len(on_time), len(sent))
    # Every telemetry frame was followed by a repeat of the current set-point.
    assert core.counters["keepalives"] >= len(steps)


def test_clip_and_refuse_nonfinite(emulator, wait_for):
    core, rec = make_core(emulator.link, u_min=-3.0, u_max=3.0)
    with core:
        core.open()
        core.start()
        wait_for(lambda: rec.steps(), 1.0, "first sample")
        r = core.command(9.0)
        assert r.accepted and r.clipped and r.voltage == 3.0
        for bad in (float("nan"), float("inf"), float("-inf")):
            r = core.command(bad)
            assert not r.accepted and "not finite" in r.reason
        wait_for(lambda: emulator.side.status()["u_applied"] == 3.0, 0.5, "3 V applied")
        assert core.counters["rejected_commands"] == 3 and core.counters["clipped_commands"] == 1
    st = emulator.side.status()
    assert st["counters"]["nonfinite_setpoints"] == 0  # a refused command never reaches the line
    assert max(s["v"] for s in emulator.side.history(500)["setpoints"]) == 3.0


def test_host_watchdog_zeroes_within_two_ts(emulator, wait_for):
    core, rec = make_core(emulator.link)
    with core:
        core.open()
        core.start()
        sent = drive(core, rec, 0.5, lambda k: 3.0)
        last_command_ns = max(r.t_ns for r in sent.values())  # when the host took it
        time.sleep(0.4)
        assert core.watchdog.trips >= 1  # more if this test was starved for 2 Ts mid-run
        hist = emulator.side.history(200)
        # The host's watchdog: its IMMEDIATE 0 V reaches the device 10 ms before 2 Ts have
        # passed since the last command, so the device's loop has it at 0 V within 2 Ts.
        zeros = [s for s in hist["setpoints"] if s["mode"] == 1 and s["v"] == 0.0 and emulator.mono_ns(s["t_us"]) > last_command_ns]
        assert zeros, hist["setpoints"]
        delay = (emulator.mono_ns(zeros[0]["t_us"]) - last_command_ns) / 1e9
        assert 2 * TS - 0.012 <= delay <= 2 * TS + 0.1, delay  # the upper slack is for a starved host
        # The voltage: 0 within 2 Ts of the last command, whichever watchdog got there first
        # (the device's fires only if this host was starved); slack for a loaded host.
        off = [e for e in hist["voltage"] if e["v"] == 0.0 and emulator.mono_ns(e["t_us"]) > last_command_ns]
        assert off, hist["voltage"]
        assert (emulator.mono_ns(off[0]["t_us"]) - last_command_ns) / 1e9 <= 2 * TS + 0.01
        time.sleep(0.15)
        assert all(s.u_applied == 0.0 for s in rec.samples[-2:])


def test_estop_on_angle_latches_refuses_and_clears(emulator, wait_for):
    core, rec = make_core(emulator.link, alpha_max=3.0)
    with core:
        core.open()
        core.start()
        drive(core, rec, 0.3, lambda k: 1.0)
        emulator.side.place(math.pi)  # upright; it stays there for a second or two
        wait_for(lambda: core.estop.latched, 0.5, "e-stop on the angle limit")
        assert "angle" in core.estop.reason
        wait_for(lambda: emulator.side.status()["estop"], 0.5, "the device latched too")
        r = core.command(1.0)
        assert not r.accepted and "e-stop latched" in r.reason
        ok, msg = core.clear_estop()
        assert not ok and "angle" in msg, msg
        emulator.side.place(0.5)
        n = len(rec.steps())
        wait_for(lambda: len(rec.steps()) > n + 1, 0.5, "a fresh sample")
        ok, msg = core.clear_estop()
        assert ok, msg
        assert not emulator.side.status()["estop"]
        assert core.command(1.0).accepted
        time.sleep(0.2)
        assert not core.estop.latched  # the stale ESTOP flag of the last interval did not re-latch


def test_estop_on_velocity_and_from_the_hardware_button(emulator, wait_for):
    core, rec = make_core(emulator.link, max_velocity=20.0)
    with core:
        core.open()
        core.start()
        wait_for(lambda: rec.steps(), 1.0, "first sample")
        emulator.side.place(0.0, 40.0)
        wait_for(lambda: core.estop.latched, 0.5, "e-stop on velocity")
        assert "velocity" in core.estop.reason
        wait_for(lambda: abs(emulator.side.status()["alpha_dot"]) < 5 and len(rec.steps()) > 0, 3.0, "the link to slow down")
        time.sleep(0.12)
        assert core.clear_estop()[0]
        emulator.side.button(True)
        wait_for(lambda: core.estop.latched, 0.5, "e-stop from the device's flag")
        assert "device reported" in core.estop.reason
        ok, msg = core.clear_estop()
        assert not ok and "ESTOP_ENGAGED" in msg
        emulator.side.button(False)
        assert core.clear_estop()[0]


def test_garbage_crc_errors_drops_and_truncation_are_counted_and_survived(emulator, wait_for):
    core, rec = make_core(emulator.link)
    with core:
        core.open()
        core.start()
        wait_for(lambda: len(rec.steps()) > 2, 1.0, "streaming")
        side = emulator.side
        side.garbage(300)
        side.corrupt(3)
        side.drop(4)
        side.truncate(2)
        side.garbage(hex="a55a10ef9000")  # a false start with a plausible header
        time.sleep(1.0)
        n = len(rec.steps())
        time.sleep(0.3)
        assert len(rec.steps()) >= n + 4  # still streaming
        assert core.state == LinkState.STREAMING
        snap = core.snapshot()
    assert snap["garbage_bytes"] >= 300
    assert snap["crc_errors"] >= 3 + 2  # corrupted, and the truncated halves
    assert snap["lost_frames"] >= 3 + 4 + 2
    steps = rec.steps()
    missing = set(range(steps[0], steps[-1] + 1)) - set(steps)
    assert len(missing) >= 9  # the lost samples are gaps in step, never invented
    assert sum(s.lost_before for s in rec.since(0)) == len(missing)


def test_disconnect_reported_nothing_stale_and_reopen_after_return(emulator, wait_for):
    core, rec = make_core(emulator.link)
    with core:
        core.open()
        core.start()
        wait_for(lambda: len(rec.steps()) > 3, 1.0, "streaming")
        emulator.side.disconnect(seconds=0.8)
        t_unplug = time.monotonic()
        wait_for(lambda: rec.lost, 0.5, "on_lost")
        assert time.monotonic() - t_unplug < 0.3
        assert core.state == LinkState.LOST and "failed" in rec.lost[0]
        n = len(rec.steps())
        time.sleep(0.2)
        assert len(rec.steps()) == n  # nothing delivered after the loss
        assert not core.command(1.0).accepted
        with pytest.raises(DriverError, match="cannot open"):
            core.open()  # the port is gone
        wait_for(lambda: os.path.exists(emulator.link), 2.0, "the port to return")
        core.open()
        core.start()
        wait_for(lambda: len(rec.steps()) > n + 3, 1.0, "streaming again")
        assert rec.steps()[n] == 0  # a new session: steps restart
        assert core.counters["disconnects"] == 1 and core.counters["sessions"] == 2


def test_silent_device_is_lost_after_telemetry_timeout(emulator, wait_for):
    core, rec = make_core(emulator.link, telemetry_timeout=0.3)
    with core:
        core.open()
        core.start()
        wait_for(lambda: rec.steps(), 1.0, "streaming")
        emulator.side.drop(1000)
        wait_for(lambda: rec.lost, 1.0, "loss by silence")
        assert "no telemetry" in rec.lost[0]


def test_close_and_exceptions_leave_zero_volts_last(emulator, wait_for):
    core, rec = make_core(emulator.link)
    with pytest.raises(RuntimeError, match="controller bug"):
        with core:
            core.open()
            core.start()
            drive(core, rec, 0.3, lambda k: 3.0)
            raise RuntimeError("controller bug")
    time.sleep(0.1)
    st = emulator.side.status()
    last = emulator.side.history(5)["setpoints"][-1]
    assert last["v"] == 0.0 and last["mode"] == 1
    assert st["u_applied"] == 0.0 and not st["streaming"]


def test_handshake_failures_name_the_problem(emulator_factory, short_tmp, wait_for):
    with pytest.raises(DriverError, match="cannot open /nonexistent/tty"):
        make_core("/nonexistent/tty")[0].open()
    master, slave = os.openpty()  # a pty with nobody behind it
    try:
        core, _ = make_core(os.ttyname(slave), handshake_timeout=0.3)
        with pytest.raises(DriverError, match="no HELLO_ACK"):
            core.open()
        assert core.state == LinkState.CLOSED
    finally:
        os.close(master)
        os.close(slave)
    emu = emulator_factory()
    core, _ = make_core(emu.link, ts=0.052)
    with pytest.raises(DriverError, match="Ts=0.05 s, not the requested 0.052 s"):
        core.open()
    with core:  # the port is free again after the refusal
        core.set_config(DriverConfig(port=emu.link))
        core.open()
    with make_core(emu.link)[0] as first:
        first.open()
        with pytest.raises(DriverError, match="cannot open"):
            make_core(emu.link)[0].open()  # exclusive: one driver per device


def test_stream_across_the_u32_clock_wrap(emulator_factory, wait_for):
    emu = emulator_factory("--clock-offset-us", str(2**32 - 400_000))
    core, rec = make_core(emu.link)
    with core:
        core.open()
        core.start()
        wait_for(lambda: len(rec.steps()) >= 16, 2.0, "16 samples")
    samples = rec.since(0)
    assert max(s.device_us for s in samples) > 2**32  # wrapped and unwrapped
    assert {b.device_us - a.device_us for a, b in zip(samples, samples[1:])} == {50_000}
    assert all(b.sample_ns > a.sample_ns for a, b in zip(samples, samples[1:]))
