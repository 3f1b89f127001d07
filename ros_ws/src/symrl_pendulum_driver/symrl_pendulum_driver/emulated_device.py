"""The emulated rig without I/O: firmware state machine and pendulum physics.

Advanced by explicit device time (``advance(now_us)``), so the timing rules of
the README's protocol can be tested deterministically; emulator.py binds it to a
pty, a side-channel socket and the wall clock.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from symrl_plants.specs import make_plant

from . import protocol as p

FIRMWARE_VERSION = 1
DEVICE_NAME = "symrl-emulator"


@dataclass
class EmulatorParams:
    mass_scale: float = 1.15  # m of eq. (14) times this
    friction_scale: float = 1.20  # Coulomb friction c times this
    plant_overrides: dict = field(default_factory=dict)  # absolute ArmPlant fields
    counts_per_rev: int = 2000
    encoder_zero: int = 0  # raw count when the link hangs down (alpha = 0)
    encoder_direction: int = 1  # +1: counts grow with alpha; -1: they fall
    noise_rad: float = 0.001  # std of the angle noise before quantisation
    # Latched set-points act this many ticks after the interval they arrived in. 0 is an
    # emulator-only mode outside the protocol: they act at the next 5 ms loop tick, as if
    # the rig had no actuation delay (to study what the delay costs a controller).
    delay_samples: int = 1
    loop_us: int = 5000  # firmware control-loop period
    pwm_levels: int = 255  # duty steps per polarity: voltage step = v_max / pwm_levels
    v_max: float = 5.0  # supply of the H-bridge
    ts_us: int = 50_000  # defaults until the host sends CONFIG
    watchdog_us: int = 100_000
    u_min: float = -5.0
    u_max: float = 5.0
    seed: int | None = None
    clock_offset_us: int = 0  # device clock = emulator time + this (test u32 wrap)
    alpha0: float = 0.0
    # Device clock ticks this much fast (ppm): a real crystal is never exact.
    clock_drift_ppm: float = 0.0

    def check(self) -> None:
        if self.encoder_direction not in (1, -1):
            raise ValueError(f"encoder_direction must be +1 or -1, got {self.encoder_direction}")
        if self.counts_per_rev <= 0:
            raise ValueError(f"counts_per_rev must be positive, got {self.counts_per_rev}")
        if self.delay_samples < 0:
            raise ValueError(f"delay_samples must be >= 0, got {self.delay_samples}")
        if self.loop_us <= 0 or self.ts_us % self.loop_us:
            raise ValueError(f"ts_us={self.ts_us} must be a positive multiple of loop_us={self.loop_us}")
        if self.pwm_levels < 1 or not self.v_max > 0:
            raise ValueError("pwm_levels must be >= 1 and v_max > 0")


def emulated_physics(prm: EmulatorParams) -> dict:
    """The emulator's pendulum as overrides of the arm's parameters (symrl_plants' ArmPlant)."""
    nominal = make_plant("arm")
    overrides = dict(m=nominal.m * prm.mass_scale, c=nominal.c * prm.friction_scale)
    overrides.update(prm.plant_overrides)
    return overrides


@dataclass
class Command:
    voltage: float
    seq: int


class EmulatedDevice:
    """Firmware state machine plus pendulum, advanced by ``advance(now_us)``.

    Times are emulator microseconds (an int from 0, never wrapping); the device
    clock sent in telemetry is that plus clock_offset_us, modulo 2**32.
    """

    def __init__(self, params: EmulatorParams | None = None):
        self.params = params or EmulatorParams()
        self.params.check()
        prm = self.params
        overrides = emulated_physics(prm)
        # One RK4 step per control-loop period, the simulator's own step size (5 ms).
        self.plant = make_plant(
            "arm", ts=prm.loop_us * 1e-6, substeps=1, u_min=-prm.v_max, u_max=prm.v_max, **overrides
        )
        self.rng = np.random.default_rng(prm.seed)
        self.state = np.array([prm.alpha0, 0.0])
        self.held_until_us = 0  # a hand holds the link where it was placed until then (``place``)
        self.t_us = 0  # time of the last processed control-loop boundary
        self.parser = p.FrameParser()
        self._rx: deque[tuple[int, p.Frame]] = deque()
        self.tx_seq = p.SeqCounter()
        self.config = p.Config(prm.ts_us, prm.watchdog_us, prm.u_min, prm.u_max)
        # Fault injections and the hardware e-stop button, set by the side channel.
        self.drop_next = 0
        self.corrupt_next = 0
        self.truncate_next = 0
        self.fault = False
        self.button_pressed = False
        self.counters = dict(
            rx_frames=0,
            tx_frames=0,
            telemetry=0,
            dropped=0,
            corrupted=0,
            truncated=0,
            watchdog_trips=0,
            setpoints=0,
            nonfinite_setpoints=0,
            ignored_setpoints=0,
            clipped=0,
            nacks=0,
            reboots=0,
        )
        self.history: deque[dict] = deque(maxlen=512)  # applied-voltage changes
        self.setpoint_log: deque[dict] = deque(maxlen=4096)  # 40 s at two per sample
        self.estop = False
        self._reboot(initial=True)

    # --- session state ------------------------------------------------------

    def _reboot(self, initial: bool = False) -> None:
        """Power-on state: what a replugged USB device comes back as."""
        self.hello_ok = False
        self.streaming = False
        self.cmd: Command | None = None
        self._pipe: deque[Command | None] = deque()
        self._latched: Command | None = None
        self.wd_tripped = False
        self.last_sp_rx_us = self.t_us
        self.sample = 0
        self.tick0_us = 0
        self.stream_t0_us: int | None = None
        self.tx_seq.reset()
        self.parser.reset()
        self._rx.clear()
        self.estop = self.button_pressed  # the latch is RAM; the button is not
        self.v = 0.0
        self.v_seq = p.SETPOINT_SEQ_NONE
        self._reset_interval()
        self._rx_errors_seen = self._rx_error_total()
        if not initial:
            self.counters["reboots"] += 1
            self._record(self.t_us, 0.0, "reboot")

    def _reset_interval(self) -> None:
        self._u_sum = 0.0
        self._steps = 0
        self._iflags = p.Flags.NONE

    def _rx_error_total(self) -> int:
        return self.parser.stats.crc_errors + self.parser.stats.length_errors

    def _record(self, t_us: int, v: float, cause: str) -> None:
        self.history.append(dict(t_us=t_us, v=v, cause=cause))

    def device_clock(self, t_us: int) -> int:
        drift = self.params.clock_drift_ppm * 1e-6
        return (t_us + int(t_us * drift) + self.params.clock_offset_us) & 0xFFFFFFFF

    # --- input --------------------------------------------------------------

    def receive(self, data: bytes, t_us: int) -> None:
        """Bytes from the host, read at emulator time t_us; acted on at the next boundary."""
        for frame in self.parser.feed(data):
            self._rx.append((t_us, frame))

    # --- time -----------------------------------------------------------------

    def next_boundary_us(self) -> int:
        return self.t_us + self.params.loop_us

    def advance(self, now_us: int) -> bytes:
        """Run every control-loop boundary up to now_us; return the bytes to send."""
        out = bytearray()
        while self.t_us + self.params.loop_us <= now_us:
            # Integrate the step [t, t + loop) under the voltage chosen at t; a held link stays put.
            if self.t_us >= self.held_until_us:
                self.state = self.plant.step(self.state, self.v)
            if self.streaming:
                self._u_sum += self.v
                self._steps += 1
            self.t_us += self.params.loop_us
            self._boundary(self.t_us, out)
        return bytes(out)

    def _boundary(self, t: int, out: bytearray) -> None:
        while self._rx and self._rx[0][0] <= t:
            rx_t, frame = self._rx.popleft()
            self._handle(frame, t, out, rx_t)
        total = self._rx_error_total()
        if total != self._rx_errors_seen:
            self._iflags |= p.Flags.RX_ERROR
            self._rx_errors_seen = total
        cfg = self.config
        # Watchdog: zero at the last boundary before the deadline, so the voltage
        # is 0 no later than watchdog_us after the last SETPOINT (README guarantee).
        if self.streaming and not self.wd_tripped and t + self.params.loop_us > self.last_sp_rx_us + cfg.watchdog_us:
            self.wd_tripped = True
            self.counters["watchdog_trips"] += 1
            self._drop_commands()
        if self.wd_tripped:
            self._iflags |= p.Flags.WATCHDOG
        if self.estop:
            self._iflags |= p.Flags.ESTOP
        if self.fault:
            self._iflags |= p.Flags.FAULT
        if self.streaming and (t - self.tick0_us) % cfg.ts_us == 0:
            self._tick(t, out)
        self._choose_voltage(t)

    def _drop_commands(self) -> None:
        self.cmd = None
        self._pipe.clear()
        self._latched = None

    def _tick(self, t: int, out: bytearray) -> None:
        prm = self.params
        alpha = self.state[0] + (self.rng.normal(0.0, prm.noise_rad) if prm.noise_rad > 0 else 0.0)
        count = prm.encoder_zero + prm.encoder_direction * int(round(alpha * prm.counts_per_rev / (2 * math.pi)))
        count = max(-(2**31), min(2**31 - 1, count))
        u_mean = self._u_sum / self._steps if self._steps else 0.0
        tel = p.Telemetry(
            sample=self.sample,
            t_us=self.device_clock(t),
            count=count,
            u_applied=u_mean,
            flags=int(self._iflags),
            setpoint_seq=self.v_seq,
            rx_errors=self._rx_error_total(),
        )
        self.sample += 1
        self._reset_interval()
        # Latch: the newest LATCHED set-point of the interval just ended enters the
        # pipeline; what leaves it is held (ZOH) until replaced.
        self._pipe.append(self._latched)
        self._latched = None
        if len(self._pipe) >= prm.delay_samples:
            leaving = self._pipe.popleft()
            if leaving is not None:
                self.cmd = leaving
        self.counters["telemetry"] += 1
        frame = p.encode_frame(p.MsgType.TELEMETRY, self.tx_seq.next(), tel.pack())
        if self.drop_next > 0:
            self.drop_next -= 1
            self.counters["dropped"] += 1
            return
        if self.corrupt_next > 0:
            self.corrupt_next -= 1
            self.counters["corrupted"] += 1
            frame = bytearray(frame)
            frame[p.HEADER_SIZE + 8] ^= 0x5A  # inside the encoder count: CRC must catch it
            frame = bytes(frame)
        elif self.truncate_next > 0:
            self.truncate_next -= 1
            self.counters["truncated"] += 1
            frame = frame[: len(frame) // 2]
        self.counters["tx_frames"] += 1
        out += frame

    def _choose_voltage(self, t: int) -> None:
        cfg = self.config
        if not self.streaming or self.estop or self.fault or self.wd_tripped or self.cmd is None:
            v, seq = 0.0, p.SETPOINT_SEQ_NONE
            cause = (
                "stopped"
                if not self.streaming
                else "estop"
                if self.estop
                else "fault"
                if self.fault
                else "watchdog"
                if self.wd_tripped
                else "no setpoint"
            )
        else:
            raw = self.cmd.voltage
            clipped = min(max(raw, cfg.u_min), cfg.u_max)
            if clipped != raw:
                self._iflags |= p.Flags.LIMIT
            step = self.params.v_max / self.params.pwm_levels
            v, seq, cause = round(clipped / step) * step, self.cmd.seq, "setpoint"
        if v != self.v:
            self._record(t, v, cause)
        self.v, self.v_seq = v, seq

    # --- firmware: one received frame -----------------------------------------

    def _send(self, out: bytearray, msg_type: p.MsgType, payload: bytes = b"") -> None:
        self.counters["tx_frames"] += 1
        out += p.encode_frame(msg_type, self.tx_seq.next(), payload)

    def _ack(self, out: bytearray, frame: p.Frame, result: p.Result) -> None:
        if result != p.Result.OK:
            self.counters["nacks"] += 1
        self._send(out, p.MsgType.ACK, p.Ack(frame.type, int(result), frame.seq).pack())

    def _handle(self, frame: p.Frame, t: int, out: bytearray, rx_t: int) -> None:
        """Act on a frame at boundary t; rx_t is when its last byte was read."""
        self.counters["rx_frames"] += 1
        try:
            msg = p.decode(frame)
        except p.ProtocolError:
            known = frame.type in {m.value for m in p.MsgType}
            self._ack(out, frame, p.Result.BAD_LENGTH if known else p.Result.UNKNOWN_TYPE)
            return
        kind = frame.type
        if kind == p.MsgType.HELLO:
            self.hello_ok = msg.protocol_version == p.PROTOCOL_VERSION
            self.streaming = False
            self._drop_commands()
            self.tx_seq.reset()
            ack = p.HelloAck(p.PROTOCOL_VERSION, FIRMWARE_VERSION, self.params.counts_per_rev, self.params.v_max, DEVICE_NAME)
            self._send(out, p.MsgType.HELLO_ACK, ack.pack())
        elif kind == p.MsgType.ESTOP:  # honoured in any state, before any handshake
            self.estop = True
            self._drop_commands()
            self._ack(out, frame, p.Result.OK)
        elif kind == p.MsgType.CLEAR_ESTOP:
            if self.button_pressed:
                self._ack(out, frame, p.Result.ESTOP_ENGAGED)
            else:
                self.estop = False
                self._drop_commands()  # a fresh SETPOINT is needed after a clear
                self._ack(out, frame, p.Result.OK)
        elif kind == p.MsgType.STOP:
            self.streaming = False
            self._drop_commands()
            self._ack(out, frame, p.Result.OK)
        elif kind in (p.MsgType.CONFIG, p.MsgType.START, p.MsgType.SETPOINT) and not self.hello_ok:
            if kind == p.MsgType.SETPOINT:
                self.counters["ignored_setpoints"] += 1
            else:
                self._ack(out, frame, p.Result.NOT_READY)
        elif kind == p.MsgType.CONFIG:
            self._configure(msg, frame, out)
        elif kind == p.MsgType.START:
            self.streaming = True
            self.sample = 0
            self.tick0_us = t
            self.stream_t0_us = t
            self._drop_commands()
            self.wd_tripped = False
            self.last_sp_rx_us = t  # the watchdog is armed from START
            self._reset_interval()
            self._ack(out, frame, p.Result.OK)
        elif kind == p.MsgType.SETPOINT:
            self._setpoint(msg, frame, rx_t)
        else:  # a device-to-host type sent to the device
            self._ack(out, frame, p.Result.UNKNOWN_TYPE)

    def _configure(self, cfg: p.Config, frame: p.Frame, out: bytearray) -> None:
        if self.streaming:
            self._ack(out, frame, p.Result.BUSY)
            return
        loop = self.params.loop_us
        vmax = self.params.v_max
        ok = (
            5_000 <= cfg.ts_us <= 1_000_000
            and loop <= cfg.watchdog_us <= 10_000_000
            and math.isfinite(cfg.u_min)
            and math.isfinite(cfg.u_max)
            and cfg.u_min <= 0.0 <= cfg.u_max
        )
        if not ok:
            self._ack(out, frame, p.Result.BAD_ARGUMENT)
            return
        # Accept the nearest period the control loop can keep, and the limits the
        # power stage can apply: CONFIG_ACK tells the host what it actually got.
        ts = max(loop, int(round(cfg.ts_us / loop)) * loop)
        accepted = p.Config(ts, cfg.watchdog_us, max(cfg.u_min, -vmax), min(cfg.u_max, vmax))
        self.config = accepted
        self._send(out, p.MsgType.CONFIG_ACK, accepted.pack())

    def _setpoint(self, sp: p.Setpoint, frame: p.Frame, rx_t: int) -> None:
        if not self.streaming:
            self.counters["ignored_setpoints"] += 1
            return
        self.counters["setpoints"] += 1
        voltage = sp.voltage
        if not math.isfinite(voltage):
            self.counters["nonfinite_setpoints"] += 1
            voltage = 0.0
        self.setpoint_log.append(dict(t_us=rx_t, v=voltage, mode=int(sp.mode), seq=frame.seq))
        # The watchdog counts from reception, not from the loop tick that acts on it.
        self.last_sp_rx_us = rx_t
        self.wd_tripped = False
        if self.estop or self.fault:
            return  # fed the watchdog, but nothing is applied while latched
        cmd = Command(voltage, frame.seq)
        if sp.mode & p.SetpointMode.IMMEDIATE or self.params.delay_samples == 0:
            self._pipe.clear()
            self._latched = None
            self.cmd = cmd
        else:
            self._latched = cmd

    # --- side channel -----------------------------------------------------------

    def place(self, alpha: float, alpha_dot: float = 0.0, hold_s: float = 0.0) -> int | None:
        """Put the link at (alpha, alpha_dot); with hold_s > 0, held at rest at alpha for that long first.

        The hold is a hand on a real rig: the controller sees the link still, so its window is full and
        true when the hand lets go, as after a start at rest. While streaming, the hand lets go at a
        sample instant, at least hold_s from now; returns that sample's index (it is the last one held,
        the first of the free motion), else (no hold, or not streaming) None."""
        if not (math.isfinite(hold_s) and hold_s >= 0):
            raise ValueError(f"hold_s must be a finite number >= 0, got {hold_s}")
        x = self.plant.check_state([alpha, alpha_dot])
        if hold_s > 0 and alpha_dot != 0:
            raise ValueError(f"a held link is at rest: alpha_dot must be 0 with hold_s > 0, got {alpha_dot}")
        self.state = x
        self.held_until_us = self.t_us + int(round(hold_s * 1e6))
        if hold_s == 0 or not self.streaming:
            return None
        # Ticks fall at tick0 + n ts; the one at t_us (if any) is already sent, so the next is sample self.sample.
        ts = self.config.ts_us
        next_tick = self.tick0_us + ((self.t_us - self.tick0_us) // ts + 1) * ts
        wait = max(0, -(-(self.held_until_us - next_tick) // ts))  # ticks, rounded up
        self.held_until_us = next_tick + wait * ts
        return self.sample + wait

    def status(self) -> dict:
        cfg = self.config
        return dict(
            alpha=float(self.state[0]),
            alpha_dot=float(self.state[1]),
            held_until_us=self.held_until_us,
            t_us=self.t_us,
            device_clock_us=self.device_clock(self.t_us),
            u_applied=self.v,
            setpoint_seq=self.v_seq,
            hello_ok=self.hello_ok,
            streaming=self.streaming,
            sample=self.sample,
            stream_t0_us=self.stream_t0_us,
            estop=self.estop,
            fault=self.fault,
            button_pressed=self.button_pressed,
            watchdog_tripped=self.wd_tripped,
            last_setpoint_rx_us=self.last_sp_rx_us,
            config=dict(ts_us=cfg.ts_us, watchdog_us=cfg.watchdog_us, u_min=cfg.u_min, u_max=cfg.u_max),
            counters=dict(self.counters),
            parser=self.parser.stats.as_dict(),
            pending_injections=dict(drop=self.drop_next, corrupt=self.corrupt_next, truncate=self.truncate_next),
        )
