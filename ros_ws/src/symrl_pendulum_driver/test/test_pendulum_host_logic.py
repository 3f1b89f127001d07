"""Calibration, safety rules, clock mapping, diagnostics levels (pure)."""

import math

import pytest

from symrl_pendulum_driver.calibration import Calibration
from symrl_pendulum_driver.diagnostics import ERROR, OK, WARN, DiagnosticsReporter, key_values
from symrl_pendulum_driver.safety import EstopLatch, HostWatchdog, Limits, VelocityTrip, gate_command, limit_violation
from symrl_pendulum_driver.timing import DeviceClock, LatencyWindow, RateMeter


def test_calibration_down_is_zero_up_is_pi():
    cal = Calibration(counts_per_rev=2000, zero_offset=300, direction=-1)
    assert cal.alpha(300) == 0.0
    assert cal.alpha(300 - 1000) == pytest.approx(math.pi)
    assert cal.alpha(300 - 3000) == pytest.approx(3 * math.pi)  # continuous: not wrapped
    assert Calibration(wrap="zero_to_two_pi").alpha(-500) == pytest.approx(1.5 * math.pi)
    assert Calibration(wrap="minus_pi_to_pi").alpha(1500) == pytest.approx(-0.5 * math.pi)


@pytest.mark.parametrize(
    "kwargs,match",
    [(dict(counts_per_rev=0), "counts_per_rev"), (dict(direction=0), "direction"), (dict(wrap="pi"), "wrap")],
)
def test_calibration_refuses_nonsense(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Calibration(**kwargs)


def test_gate_clips_refuses_nonfinite_and_estop():
    lim = Limits(-5.0, 5.0)
    assert gate_command(7.5, lim, None).voltage == 5.0 and gate_command(7.5, lim, None).clipped
    assert gate_command(-9, lim, None).voltage == -5.0
    ok = gate_command(2.0, lim, None)
    assert ok.accepted and ok.voltage == 2.0 and not ok.clipped
    for bad in (math.nan, math.inf, -math.inf):
        r = gate_command(bad, lim, None)
        assert not r.accepted and "not finite" in r.reason
    r = gate_command(1.0, lim, "angle too big")
    assert not r.accepted and "e-stop latched (angle too big)" in r.reason


def test_limits_must_contain_zero_and_be_ordered():
    with pytest.raises(ValueError, match="contain 0"):
        Limits(1.0, 5.0)
    with pytest.raises(ValueError, match="max_velocity"):
        Limits(max_velocity=0.0)
    with pytest.raises(ValueError, match="alpha_min"):
        Limits(alpha_min=2.0, alpha_max=1.0)


def test_limit_violation_reasons():
    lim = Limits(max_velocity=50.0, alpha_min=-1.0, alpha_max=7.0)
    assert limit_violation(3.0, 49.0, lim) is None
    assert limit_violation(3.0, None, lim) is None
    assert "velocity" in limit_violation(3.0, -51.0, lim)
    assert "angle 7.500" in limit_violation(7.5, 0.0, lim)
    assert "not finite" in limit_violation(math.nan, 0.0, lim)


def test_velocity_trip_needs_consecutive_samples():
    lim = Limits(max_velocity=50.0)
    trip = VelocityTrip(samples=2)
    assert trip.check(80.0, lim) is None  # one spike: a glitch or a placed pendulum
    assert trip.check(10.0, lim) is None
    assert trip.check(-80.0, lim) is None
    reason = trip.check(-70.0, lim)
    assert reason and "2 consecutive samples" in reason
    assert VelocityTrip(samples=1).check(51.0, lim) is not None
    with pytest.raises(ValueError, match="velocity_trip_samples"):
        VelocityTrip(samples=0)


def test_estop_latch_keeps_first_reason_until_cleared():
    latch = EstopLatch()
    assert latch.trip("first") and not latch.trip("second")
    assert latch.reason == "first" and latch.trips == 1
    latch.clear()
    assert not latch.latched and latch.trip("third") and latch.trips == 2


def test_host_watchdog_fires_once_per_silence():
    wd = HostWatchdog(100)
    assert not wd.expired(10**9)  # not armed before a command
    wd.feed(1000)
    assert not wd.expired(1099)
    assert wd.expired(1100) and not wd.expired(1200)
    assert wd.trips == 1
    wd.feed(2000)
    assert wd.deadline_ns() == 2100


def test_device_clock_unwraps_u32():
    clk = DeviceClock()
    seq = [2**32 - 100_000, 2**32 - 50_000, 0, 50_000]
    assert [clk.unwrap(t) for t in seq] == [2**32 - 100_000, 2**32 - 50_000, 2**32, 2**32 + 50_000]


def test_device_clock_offset_is_the_fastest_frame_and_follows_a_slow_device():
    clk = DeviceClock(creep_ppm=100)
    # Device clock 40 ppm slow relative to the host; latencies 1 to 4 ms.
    latencies = [3e6, 1e6, 4e6, 2e6, 1e6, 3e6] * 200
    host0 = 5_000_000_000
    errors = []
    for k, lat in enumerate(latencies):
        true_ns = host0 + k * 50_000_000
        dev_us = int(k * 50_000 * (1 - 40e-6))
        est = clk.observe(dev_us, int(true_ns + lat))
        errors.append(est - true_ns)
    # The estimate is late by about the minimum latency (1 ms), never early, and does
    # not drift away over the 60 s (a device 40 ppm slow drifts 2.4 ms).
    assert all(0.9e6 <= e <= 1.3e6 for e in errors[10:]), (min(errors[10:]), max(errors[10:]))


def test_latency_window_percentiles():
    win = LatencyWindow(size=100)
    assert win.percentile(50) is None
    for v in range(1, 201):
        win.add(float(v))
    assert len(win) == 100  # only the newest 100: 101..200
    assert win.percentile(50) == 150.0 and win.percentile(99) == 199.0 and win.max() == 200.0


def test_rate_meter():
    rm = RateMeter(0)
    rm.tick(20)
    assert rm.read(1_000_000_000) == pytest.approx(20.0)
    assert rm.read(2_000_000_000) == 0.0


def _snap(**kw):
    base = dict(state="streaming", frame_rate_hz=20.0, crc_errors=0, length_errors=0, lost_frames=0,
                decode_errors=0, garbage_bytes=0, estop_latched=False, estop_reason=None, fault=False)
    base.update(kw)
    return base


def test_diagnostics_levels():
    rep = DiagnosticsReporter(expected_rate_hz=20.0)
    assert rep.report(_snap(), "active", None)[0] == OK
    level, msg = rep.report(_snap(crc_errors=3, lost_frames=3), "active", None)
    assert level == WARN and "3 crc errors" in msg and "3 lost frames" in msg
    assert rep.report(_snap(crc_errors=3, lost_frames=3), "active", None)[0] == OK  # nothing new
    level, msg = rep.report(_snap(frame_rate_hz=12.0, crc_errors=3, lost_frames=3), "active", None)
    assert level == WARN and "frame rate 12.0 Hz" in msg
    assert rep.report(_snap(estop_latched=True, estop_reason="x"), "active", None)[0] == WARN
    assert rep.report(_snap(fault=True), "active", None)[0] == ERROR
    level, msg = rep.report(_snap(state="lost"), "unconfigured", "device lost: read failed")
    assert level == ERROR and "device lost" in msg
    level, msg = rep.report(_snap(state="lost", lost_reason="read failed: EIO"), "active", None)
    assert level == ERROR and "read failed: EIO" in msg
    assert rep.report(_snap(state="closed"), "unconfigured", None) == (OK, "unconfigured, device closed")
    assert dict(key_values(dict(a=1.23456, b=None, c=3)))["a"] == "1.235"
