"""The emulated firmware and physics, advanced on simulated time (no pty, no clock).

These pin down the timing rules of the README exactly: when a set-point acts,
when the watchdog zeroes, what u_applied means.
"""

import math

import numpy as np
import pytest

from symrl_pendulum_driver import protocol as p
from symrl_pendulum_driver.emulator import EmulatedDevice, EmulatorParams
from symrl_plants.specs import make_plant

TS = 50_000
LOOP = 5_000


class Host:
    """A minimal host on simulated time: sends frames, collects decoded replies."""

    def __init__(self, **params):
        params.setdefault("noise_rad", 0.0)
        params.setdefault("seed", 0)
        self.dev = EmulatedDevice(EmulatorParams(**params))
        self.seq = p.SeqCounter()
        self.parser = p.FrameParser()
        self.t = 0
        self.inbox = []  # (frame, msg)

    def send(self, msg_type, payload=b"", at=None):
        seq = self.seq.next()
        self.dev.receive(p.encode_frame(msg_type, seq, payload), self.t if at is None else at)
        return seq

    def run_until(self, t_us):
        out = self.dev.advance(t_us)
        self.t = t_us
        for f in self.parser.feed(out):
            self.inbox.append((f, p.decode(f)))

    def take(self, msg_type=None):
        got = [(f, m) for f, m in self.inbox if msg_type is None or f.type == msg_type]
        self.inbox = [(f, m) for f, m in self.inbox if not (msg_type is None or f.type == msg_type)]
        return got

    def telemetry(self):
        return [m for _, m in self.take(p.MsgType.TELEMETRY)]

    def start(self, config=p.Config(TS, 2 * TS, -5.0, 5.0)):
        self.send(p.MsgType.HELLO, p.Hello().pack())
        self.send(p.MsgType.CONFIG, config.pack())
        self.send(p.MsgType.START)
        self.run_until(self.t + LOOP)  # all three handled at the next boundary
        replies = self.take()
        return replies


def test_handshake_config_start_and_sample_zero():
    h = Host()
    replies = h.start()
    types = [f.type for f, _ in replies]
    assert types == [p.MsgType.HELLO_ACK, p.MsgType.CONFIG_ACK, p.MsgType.ACK, p.MsgType.TELEMETRY]
    assert [f.seq for f, _ in replies] == [0, 1, 2, 3]  # HELLO restarts the device's numbering
    hello = replies[0][1]
    assert hello.protocol_version == p.PROTOCOL_VERSION and hello.counts_per_rev == 2000
    tel0 = replies[3][1]
    assert tel0.sample == 0 and tel0.u_applied == 0.0 and tel0.setpoint_seq == p.SETPOINT_SEQ_NONE


def test_refusals_name_the_reason():
    h = Host()
    h.send(p.MsgType.CONFIG, p.Config(TS, TS, -5, 5).pack())
    h.send(p.MsgType.START)
    h.run_until(LOOP)
    assert [m.result for _, m in h.take(p.MsgType.ACK)] == [p.Result.NOT_READY] * 2
    h.send(p.MsgType.HELLO, p.Hello().pack())
    h.send(p.MsgType.CONFIG, p.Config(TS, TS, 1.0, 5.0).pack())  # 0 V outside the limits
    h.send(p.MsgType.CONFIG, p.Config(2_000, TS, -5, 5).pack())  # faster than 5 ms
    h.send(0x42)
    h.send(p.MsgType.SETPOINT, b"\x00")  # wrong length
    h.run_until(2 * LOOP)
    acks = [m for _, m in h.take(p.MsgType.ACK)]
    assert [a.result for a in acks] == [p.Result.BAD_ARGUMENT, p.Result.BAD_ARGUMENT, p.Result.UNKNOWN_TYPE, p.Result.BAD_LENGTH]
    h.send(p.MsgType.START)
    h.send(p.MsgType.CONFIG, p.Config(TS, TS, -5, 5).pack())
    h.run_until(3 * LOOP)
    assert [m.result for _, m in h.take(p.MsgType.ACK)] == [p.Result.OK, p.Result.BUSY]


def test_config_ack_reports_what_was_accepted():
    h = Host(v_max=4.0)
    h.send(p.MsgType.HELLO, p.Hello().pack())
    h.send(p.MsgType.CONFIG, p.Config(52_000, 100_000, -5.0, 5.0).pack())
    h.run_until(LOOP)
    (cfg,) = [m for _, m in h.take(p.MsgType.CONFIG_ACK)]
    assert cfg == p.Config(50_000, 100_000, -4.0, 4.0)  # the loop's grid, the stage's supply


def test_telemetry_at_ts_on_the_device_clock():
    h = Host()
    h.start()
    h.run_until(h.t + 20 * TS)
    tel = h.telemetry()
    assert [t.sample for t in tel] == list(range(1, 21))
    assert set(np.diff([t.t_us for t in tel])) == {TS}


def test_latched_setpoint_acts_one_sample_later_and_is_reported_after_it():
    h = Host()
    h.start()
    t0 = h.t  # sample 0 instant
    h.run_until(t0 + TS)  # sample 1
    h.take()
    seq = h.send(p.MsgType.SETPOINT, p.Setpoint(2.0).pack(), at=t0 + TS + 2_000)  # answers sample 1
    h.run_until(t0 + 4 * TS)
    tel = {t.sample: t for t in h.telemetry()}
    assert tel[2].u_applied == 0.0  # interval [1, 2): the set-point was only latched
    assert tel[3].u_applied == pytest.approx(2.0, abs=1e-6)  # interval [2, 3): applied
    assert tel[3].setpoint_seq == seq


def test_delay_samples_two():
    h = Host(delay_samples=2)
    h.start()
    t0 = h.t
    for k in range(6):
        h.send(p.MsgType.SETPOINT, p.Setpoint(float(k)).pack(), at=t0 + k * TS + 1_000)
    h.run_until(t0 + 7 * TS)
    u = [t.u_applied for t in h.telemetry()]  # samples 1..7
    # set-point k arrives in [k, k+1), is latched at k+1, acts over [k+2, k+3), reported at k+3
    assert u[:3] == [0.0, 0.0, 0.0]
    assert u[3:7] == pytest.approx([1.0, 2.0, 3.0, 4.0], abs=0.02)


def test_delay_samples_zero_acts_on_arrival():
    h = Host(delay_samples=0)
    h.start()
    t0 = h.t
    h.send(p.MsgType.SETPOINT, p.Setpoint(2.0).pack(), at=t0 + TS + 2_000)  # answers sample 1
    h.run_until(t0 + 3 * TS)
    u = {t.sample: t.u_applied for t in h.telemetry()}
    assert u[2] == pytest.approx(2.0 * 45 / 50, abs=1e-6)  # on from the 5 ms tick after arrival
    assert u[3] == pytest.approx(2.0, abs=1e-6)


def test_voltage_quantised_and_clipped_with_limit_flag():
    h = Host()
    h.start(p.Config(TS, 2 * TS, -3.0, 3.0))
    t0 = h.t
    h.send(p.MsgType.SETPOINT, p.Setpoint(1.234).pack(), at=t0 + 1_000)
    h.send(p.MsgType.SETPOINT, p.Setpoint(4.0).pack(), at=t0 + TS + 1_000)
    h.run_until(t0 + 3 * TS)
    tel = h.telemetry()
    step = 5.0 / 255
    assert tel[1].u_applied == pytest.approx(round(1.234 / step) * step, abs=1e-6)
    assert not tel[1].flags & p.Flags.LIMIT
    assert tel[2].u_applied == pytest.approx(round(3.0 / step) * step, abs=1e-6)
    assert tel[2].flags & p.Flags.LIMIT


@pytest.mark.parametrize("watchdog_us", [2 * TS, 75_000])
def test_device_watchdog_zeroes_no_later_than_its_timeout(watchdog_us):
    h = Host()
    h.start(p.Config(TS, watchdog_us, -5.0, 5.0))
    t0 = h.t
    last_rx = t0 + 2 * TS + 3_000
    for k in range(3):
        h.send(p.MsgType.SETPOINT, p.Setpoint(3.0).pack(), at=t0 + k * TS + 3_000)
    h.run_until(t0 + 10 * TS)
    zero = [e for e in h.dev.history if e["v"] == 0.0 and e["cause"] == "watchdog"]
    assert zero, list(h.dev.history)
    assert last_rx + watchdog_us - LOOP < zero[0]["t_us"] <= last_rx + watchdog_us
    tel = h.telemetry()
    assert any(t.flags & p.Flags.WATCHDOG for t in tel)
    assert tel[-1].u_applied == 0.0 and tel[-1].setpoint_seq == p.SETPOINT_SEQ_NONE
    assert h.dev.counters["watchdog_trips"] == 1


def test_watchdog_stays_quiet_while_setpoints_arrive_each_period():
    h = Host()
    h.start()
    t0 = h.t
    for k in range(40):
        h.send(p.MsgType.SETPOINT, p.Setpoint(1.0).pack(), at=t0 + k * TS + 4_000)
    h.run_until(t0 + 40 * TS)
    assert h.dev.counters["watchdog_trips"] == 0
    assert not any(t.flags & p.Flags.WATCHDOG for t in h.telemetry())


def test_immediate_setpoint_acts_within_one_loop_period_and_cancels_the_pending_one():
    h = Host()
    h.start()
    t0 = h.t
    h.send(p.MsgType.SETPOINT, p.Setpoint(4.0).pack(), at=t0 + 1_000)
    h.run_until(t0 + TS + 10_000)  # 4 V applying since sample 1
    h.send(p.MsgType.SETPOINT, p.Setpoint(-2.0).pack(), at=t0 + TS + 11_000)  # latched for tick 2
    h.send(p.MsgType.SETPOINT, p.Setpoint(0.0, p.SetpointMode.IMMEDIATE).pack(), at=t0 + TS + 12_000)
    h.run_until(t0 + 4 * TS)
    change = [e for e in h.dev.history if e["t_us"] > t0 + TS + 10_000][0]
    assert change["v"] == 0.0 and change["t_us"] - (t0 + TS + 12_000) <= LOOP
    tel = {t.sample: t for t in h.telemetry()}
    # interval [1, 2): 4 V for 15 ms of 50, then 0
    assert tel[2].u_applied == pytest.approx(4.0 * 15 / 50, abs=1e-6)
    assert tel[3].u_applied == 0.0  # the latched -2 V was cancelled


def test_estop_latches_zeroes_and_needs_clear_and_a_fresh_setpoint():
    h = Host()
    h.start()
    t0 = h.t
    for k in range(3):
        h.send(p.MsgType.SETPOINT, p.Setpoint(3.0).pack(), at=t0 + k * TS + 1_000)
    h.send(p.MsgType.ESTOP, at=t0 + 2 * TS + 20_000)
    for k in range(3, 5):
        h.send(p.MsgType.SETPOINT, p.Setpoint(3.0).pack(), at=t0 + k * TS + 1_000)  # ignored
    h.run_until(t0 + 5 * TS)
    assert h.dev.estop and h.dev.v == 0.0
    tel = {t.sample: t for t in h.telemetry()}
    assert tel[3].flags & p.Flags.ESTOP and tel[4].u_applied == 0.0
    h.send(p.MsgType.CLEAR_ESTOP, at=t0 + 5 * TS + 1_000)
    h.run_until(t0 + 6 * TS)
    assert [m.result for _, m in h.take(p.MsgType.ACK)][-1] == p.Result.OK
    assert h.dev.v == 0.0  # no voltage until a SETPOINT after the clear
    h.send(p.MsgType.SETPOINT, p.Setpoint(1.0).pack(), at=t0 + 6 * TS + 1_000)
    h.run_until(t0 + 7 * TS + LOOP)
    assert h.dev.v == pytest.approx(1.0, abs=0.01)


def test_hardware_button_blocks_clear():
    h = Host()
    h.start()
    h.dev.button_pressed = True
    h.dev.estop = True
    h.send(p.MsgType.CLEAR_ESTOP)
    h.run_until(h.t + LOOP)
    assert [m.result for _, m in h.take(p.MsgType.ACK)] == [p.Result.ESTOP_ENGAGED]
    h.dev.button_pressed = False
    h.send(p.MsgType.CLEAR_ESTOP)
    h.run_until(h.t + LOOP)
    assert [m.result for _, m in h.take(p.MsgType.ACK)] == [p.Result.OK]


def test_fault_and_nonfinite_setpoint_give_zero():
    h = Host()
    h.start()
    t0 = h.t
    h.send(p.MsgType.SETPOINT, p.Setpoint(float("nan")).pack(), at=t0 + 1_000)
    h.run_until(t0 + 2 * TS)
    assert h.dev.v == 0.0 and h.dev.counters["nonfinite_setpoints"] == 1
    h.send(p.MsgType.SETPOINT, p.Setpoint(2.0).pack(), at=t0 + 2 * TS + 1_000)
    h.run_until(t0 + 3 * TS + LOOP)
    assert h.dev.v == pytest.approx(2.0, abs=0.01)
    h.dev.fault = True
    h.run_until(h.t + LOOP)
    assert h.dev.v == 0.0
    h.run_until(h.t + TS)
    assert h.telemetry()[-1].flags & p.Flags.FAULT


def test_encoder_zero_direction_and_resolution():
    h = Host(encoder_zero=1234, encoder_direction=-1, counts_per_rev=4096)
    h.start()
    h.dev.place(math.pi / 2)
    h.run_until(h.t + TS)
    (tel,) = h.telemetry()
    alpha = h.dev.state[0]  # the true angle at that sample (gravity pulled it down a little)
    assert 1.2 < alpha < math.pi / 2
    assert tel.count == 1234 - round(alpha * 4096 / (2 * math.pi))


def test_trajectory_matches_the_off_nominal_plant_with_one_sample_delay():
    """Physics plumbing: the sampled counts are eq. (14) with m, c off nominal,
    integrated under the delayed, quantised voltage sequence."""
    h = Host(mass_scale=1.2, friction_scale=0.9)
    h.start()
    t0 = h.t
    rng = np.random.default_rng(4)
    volts = rng.choice(np.arange(-5.0, 6.0), size=40)
    for k, v in enumerate(volts):
        h.send(p.MsgType.SETPOINT, p.Setpoint(float(v)).pack(), at=t0 + k * TS + 2_000)
    h.run_until(t0 + 40 * TS)
    counts = np.array([t.count for t in h.telemetry()])  # samples 1..40
    nominal = make_plant("arm")
    plant = make_plant("arm", ts=0.005, substeps=1, m=nominal.m * 1.2, c=nominal.c * 0.9)
    x = np.zeros(2)
    applied = np.concatenate([[0.0], volts])  # u over [k, k+1) is the set-point answering k-1
    expect = []
    for k in range(40):
        for _ in range(10):
            x = plant.step(x, applied[k])
        expect.append(round(x[0] * 2000 / (2 * math.pi)))
    assert np.array_equal(counts, np.array(expect))


def test_u32_clock_wraps():
    h = Host(clock_offset_us=2**32 - 3 * TS)
    h.start()
    h.run_until(h.t + 6 * TS)
    stamps = [t.t_us for t in h.telemetry()]
    assert min(stamps) < TS * 4 and max(stamps) > 2**32 - 3 * TS  # it wrapped
    assert all(((b - a) & 0xFFFFFFFF) == TS for a, b in zip(stamps, stamps[1:]))


def test_fault_injections_seen_by_a_host_parser():
    h = Host()
    h.start()
    h.dev.drop_next, h.dev.corrupt_next, h.dev.truncate_next = 2, 1, 1
    h.run_until(h.t + 10 * TS)
    tel = h.telemetry()
    samples = [t.sample for t in tel]
    # Dropped: 1, 2. Corrupted: 3 (CRC). Truncated: 4, whose half-frame eats into 5's bytes
    # until the CRC fails and the parser resynchronises inside them.
    assert samples[0] == 5 or samples[0] == 6
    assert samples[-1] == 10
    assert h.parser.stats.crc_errors >= 2


def test_hello_restarts_the_session():
    h = Host()
    h.start()
    h.run_until(h.t + 3 * TS)
    h.take()
    h.send(p.MsgType.HELLO, p.Hello().pack())
    h.run_until(h.t + 3 * TS)
    replies = h.take()
    assert [f.type for f, _ in replies] == [p.MsgType.HELLO_ACK] and replies[0][0].seq == 0
    assert not h.dev.streaming
    assert h.dev.estop is False


def test_params_are_checked():
    with pytest.raises(ValueError, match="delay_samples"):
        EmulatedDevice(EmulatorParams(delay_samples=-1))
    with pytest.raises(ValueError, match="encoder_direction"):
        EmulatedDevice(EmulatorParams(encoder_direction=2))
    with pytest.raises(ValueError, match="multiple of loop_us"):
        EmulatedDevice(EmulatorParams(ts_us=52_000))


def test_a_held_link_stays_put_under_any_voltage_and_falls_when_let_go():
    """place(..., hold_s): a hand holds the link at rest, whatever the controller sends, and lets go at the
    sample place() names: that sample still reads the placed angle, the next one has moved."""
    h = Host(counts_per_rev=2**20)
    h.start()
    h.run_until(h.t + TS + 2 * LOOP)  # between two samples
    h.take()
    release = h.dev.place(math.pi / 2, hold_s=3.5 * TS * 1e-6)
    # 3.5 samples from 0.2 of a sample past sample 1: rounded up to sample 5 (2, 3, 4 and 5 read the held link).
    assert release == h.dev.sample + 3 == 5
    for k in range(6):  # full voltage every sample (the watchdog would zero a lone set-point)
        h.send(p.MsgType.SETPOINT, p.Setpoint(5.0).pack(), at=h.t + k * TS + 1_000)
    h.run_until(h.t + 6 * TS)
    alpha = {t.sample: t.count * 2 * math.pi / 2**20 for t in h.telemetry()}
    held = [alpha[s] for s in range(release - 3, release + 1)]
    assert held == pytest.approx([math.pi / 2] * 4, abs=1e-5)  # under 5 V the held link did not move ...
    assert abs(alpha[release + 1] - math.pi / 2) > 1e-3  # ... and let go, it does at once
    with pytest.raises(ValueError, match="hold_s"):
        h.dev.place(0.0, hold_s=-1.0)
    with pytest.raises(ValueError, match="alpha_dot"):
        h.dev.place(0.0, 1.0, hold_s=0.5)
