"""A pendulum rig on a pseudo-terminal: firmware and physics, for tests and demos.

Run it (``ros2 run symrl_pendulum_driver emulator`` or ``python -m
symrl_pendulum_driver.emulator``); its first line on stdout is JSON naming the
serial port to open and the side channel::

    {"event": "ready", "port": "/dev/pts/7", "link": "/tmp/pend.tty", "side_channel": "/tmp/pend.sock", ...}

It speaks the device protocol of protocol.py byte for byte, in real time on its
own clock, and simulates eq. (14) with symrl_plants' ArmPlant, made to behave
like a real rig rather than like the simulator node:

- parameters off nominal (mass and Coulomb friction scaled, any other overridable);
- encoder quantisation (counts per revolution, its own zero and direction);
- Gaussian measurement noise on the angle before quantisation;
- set-points latched at the next sample tick (one-sample actuation delay, more
  with --delay-samples);
- voltage quantised to the PWM resolution of the power stage;
- the device watchdog, e-stop latch and limits of the README.

The firmware's control loop runs every --loop-us (5 ms): immediate set-points,
e-stop and the watchdog act on that grid, and the physics is integrated with
RK4 on the same grid.

The side channel (a Unix stream socket, newline-delimited JSON, documented in
the README) places the pendulum, injects faults and reports state. It is not
part of the device protocol: a real rig has none.

``EmulatedDevice`` is the firmware and physics advanced by explicit device
time, with no I/O, so its timing can be tested deterministically;
``EmulatorIO`` binds it to the pty, the socket and the wall clock.
"""

from __future__ import annotations

import argparse
import errno
import json
import math
import os
import select
import signal
import socket
import sys
import time
import tty
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from symrl_plants.dynamics import make_plant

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
        nominal = make_plant("arm")
        overrides = dict(m=nominal.m * prm.mass_scale, c=nominal.c * prm.friction_scale)
        overrides.update(prm.plant_overrides)
        # One RK4 step per control-loop period, the simulator's own step size (5 ms).
        self.plant = make_plant(
            "arm", ts=prm.loop_us * 1e-6, substeps=1, u_min=-prm.v_max, u_max=prm.v_max, **overrides
        )
        self.rng = np.random.default_rng(prm.seed)
        self.state = np.array([prm.alpha0, 0.0])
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
            # Integrate the step [t, t + loop) under the voltage chosen at t.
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

    def place(self, alpha: float, alpha_dot: float = 0.0) -> None:
        x = self.plant.check_state([alpha, alpha_dot])
        self.state = x

    def status(self) -> dict:
        cfg = self.config
        return dict(
            alpha=float(self.state[0]),
            alpha_dot=float(self.state[1]),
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


def _random_garbage(rng: np.random.Generator, n: int) -> bytes:
    return rng.integers(0, 256, size=n, dtype=np.uint8).tobytes()


class EmulatorIO:
    """The device on a pty, its side channel on a Unix socket, in real time."""

    def __init__(self, device: EmulatedDevice, side_channel: str, link: str | None = None, log=None):
        self.device = device
        self.side_path = side_channel
        self.link = link
        self.log = log or (lambda msg: print(f"[emulator] {msg}", file=sys.stderr, flush=True))
        self.epoch_ns = time.monotonic_ns()
        self.master: int | None = None
        self.slave: int | None = None
        self.port: str | None = None
        self.connected = False
        self.reconnect_at_us: int | None = None
        self.outbox = bytearray()
        self.tx_overflow = 0
        self.disconnects = 0
        self.running = True
        self._clients: dict[socket.socket, bytearray] = {}
        self._garbage_rng = np.random.default_rng(None if device.params.seed is None else device.params.seed + 1)
        self._server = self._listen(side_channel)
        self._open_pty()

    # --- clock ------------------------------------------------------------------

    def now_us(self) -> int:
        return (time.monotonic_ns() - self.epoch_ns) // 1000

    # --- pty ----------------------------------------------------------------------

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        # Raw mode before any host opens it: no echo or line editing, ever.
        tty.setraw(slave)
        os.set_blocking(master, False)
        self.master, self.slave = master, slave
        self.port = os.ttyname(slave)
        self.connected = True
        if self.link:
            tmp = f"{self.link}.tmp{os.getpid()}"
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
            os.symlink(self.port, tmp)
            os.replace(tmp, self.link)  # atomic: a host never sees a half-made link

    def _close_pty(self) -> None:
        if self.link:
            try:
                if os.path.islink(self.link) and os.readlink(self.link) == self.port:
                    os.unlink(self.link)
            except OSError:
                pass
        for fd in (self.master, self.slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self.master = self.slave = None
        self.connected = False
        self.outbox.clear()

    def disconnect(self, seconds: float | None) -> None:
        """Unplug: the port vanishes (the host's reads fail) and the MCU loses power."""
        if self.connected:
            self._close_pty()
            self.disconnects += 1
            self.device._reboot()
            self.log(f"disconnected (port {self.port} gone)")
        self.reconnect_at_us = None if seconds is None else self.now_us() + int(seconds * 1e6)

    def connect(self) -> None:
        self.reconnect_at_us = None
        if not self.connected:
            self._open_pty()
            self.log(f"reconnected on {self.port}")
            self._announce("reconnected")

    def _announce(self, event: str) -> None:
        line = dict(event=event, port=self.port, link=self.link, side_channel=self.side_path, pid=os.getpid())
        print(json.dumps(line), flush=True)

    # --- side channel ----------------------------------------------------------

    def _listen(self, path: str) -> socket.socket:
        try:
            os.unlink(path)
        except FileNotFoundError:
            pass
        srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        srv.bind(path)
        srv.listen(8)
        srv.setblocking(False)
        return srv

    def _side_command(self, req: dict) -> dict:
        dev = self.device
        cmd = req.get("cmd")
        if cmd == "status":
            st = dev.status()
            st.update(
                port=self.port,
                link=self.link,
                connected=self.connected,
                disconnects=self.disconnects,
                tx_overflow=self.tx_overflow,
                epoch_monotonic_ns=self.epoch_ns,
                clock_offset_us=dev.params.clock_offset_us,
                now_us=self.now_us(),
                loop_us=dev.params.loop_us,
                counts_per_rev=dev.params.counts_per_rev,
                encoder_zero=dev.params.encoder_zero,
                encoder_direction=dev.params.encoder_direction,
            )
            return st
        if cmd == "place":
            dev.place(float(req["alpha"]), float(req.get("alpha_dot", 0.0)))
            return dict(alpha=float(dev.state[0]), alpha_dot=float(dev.state[1]))
        if cmd == "garbage":
            data = bytes.fromhex(req["hex"]) if "hex" in req else _random_garbage(self._garbage_rng, int(req.get("n", 64)))
            self._write(data)
            return dict(sent=len(data))
        if cmd in ("drop", "corrupt", "truncate"):
            n = int(req.get("n", 1))
            if n < 0:
                raise ValueError(f"n must be >= 0, got {n}")
            setattr(dev, f"{cmd}_next", getattr(dev, f"{cmd}_next") + n)
            return dict(pending=getattr(dev, f"{cmd}_next"))
        if cmd == "disconnect":
            seconds = req.get("seconds")
            self.disconnect(None if seconds is None else float(seconds))
            return dict(connected=self.connected)
        if cmd == "connect":
            self.connect()
            return dict(connected=self.connected, port=self.port)
        if cmd == "fault":
            dev.fault = bool(req.get("on", True))
            return dict(fault=dev.fault)
        if cmd == "button":
            dev.button_pressed = bool(req.get("pressed", True))
            if dev.button_pressed:
                dev.estop = True
                dev._drop_commands()
            return dict(button_pressed=dev.button_pressed, estop=dev.estop)
        if cmd == "history":
            n = int(req.get("n", 64))
            return dict(
                voltage=list(dev.history)[-n:],
                setpoints=list(dev.setpoint_log)[-n:],
                epoch_monotonic_ns=self.epoch_ns,
            )
        if cmd == "quit":
            self.running = False
            return {}
        raise ValueError(f"unknown side-channel command {cmd!r}")

    def _serve_client(self, conn: socket.socket) -> None:
        try:
            data = conn.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._clients.pop(conn, None)
            conn.close()
            return
        buf = self._clients[conn]
        buf += data
        while b"\n" in buf:
            line, _, rest = bytes(buf).partition(b"\n")
            buf[:] = rest
            try:
                req = json.loads(line)
                if not isinstance(req, dict):
                    raise ValueError("request must be a JSON object")
                reply = dict(ok=True, **self._side_command(req))
            except Exception as exc:  # a bad request must never stop the device
                reply = dict(ok=False, error=f"{type(exc).__name__}: {exc}")
            try:
                conn.setblocking(True)
                conn.sendall((json.dumps(reply) + "\n").encode())
                conn.setblocking(False)
            except OSError:
                self._clients.pop(conn, None)
                conn.close()
                return

    # --- line I/O ----------------------------------------------------------------

    def _write(self, data: bytes) -> None:
        if not self.connected or not data:
            return
        self.outbox += data
        self._flush()

    def _flush(self) -> None:
        while self.outbox and self.master is not None:
            try:
                n = os.write(self.master, self.outbox)
            except BlockingIOError:
                # Nobody reads the port: keep a little, drop the rest, as a UART FIFO would.
                if len(self.outbox) > 4096:
                    self.tx_overflow += len(self.outbox) - 4096
                    del self.outbox[: len(self.outbox) - 4096]
                return
            except OSError as exc:
                self.log(f"write failed: {exc}")
                return
            del self.outbox[:n]

    def _read(self) -> None:
        try:
            data = os.read(self.master, 4096)
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno == errno.EIO:  # no host on the slave side: nothing to read
                return
            raise
        if data:
            self.device.receive(data, self.now_us())

    def run(self) -> None:
        dev = self.device
        while self.running:
            now = self.now_us()
            if self.reconnect_at_us is not None and now >= self.reconnect_at_us:
                self.connect()
            wake = dev.next_boundary_us()
            if self.reconnect_at_us is not None:
                wake = min(wake, self.reconnect_at_us)
            timeout = max(0.0, (wake - now) / 1e6)
            rlist = [self._server, *self._clients]
            if self.master is not None:
                rlist.append(self.master)
            try:
                readable, _, _ = select.select(rlist, [], [], timeout)
            except InterruptedError:
                continue
            for fd in readable:
                if fd is self._server:
                    try:
                        conn, _ = self._server.accept()
                        conn.setblocking(False)
                        self._clients[conn] = bytearray()
                    except BlockingIOError:
                        pass
                elif fd == self.master:
                    self._read()
                else:
                    self._serve_client(fd)
            out = dev.advance(self.now_us())
            if self.connected:
                self._write(out)
            self._flush()

    def close(self) -> None:
        self._close_pty()
        for conn in list(self._clients):
            conn.close()
        self._server.close()
        try:
            os.unlink(self.side_path)
        except FileNotFoundError:
            pass


def _parse_overrides(items: list[str]) -> dict:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--param expects NAME=VALUE, got {item!r}")
        try:
            out[name] = float(value)
        except ValueError:
            raise SystemExit(f"--param {name}: {value!r} is not a number") from None
    return out


def build_arg_parser() -> argparse.ArgumentParser:
    d = EmulatorParams()
    ap = argparse.ArgumentParser(
        prog="emulator",
        description="Emulated inverted-pendulum rig on a pseudo-terminal (see the package README).",
    )
    ap.add_argument("--link", help="keep a symlink here pointing at the current pty (stable across reconnects)")
    ap.add_argument(
        "--side-channel",
        help="Unix socket path of the side channel (default: /tmp/symrl_emulator_<pid>.sock)",
    )
    ap.add_argument("--mass-scale", type=float, default=d.mass_scale, help="m of eq. (14) times this")
    ap.add_argument("--friction-scale", type=float, default=d.friction_scale, help="Coulomb friction c times this")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="absolute ArmPlant parameter (J, R, b, K, l, ...)")
    ap.add_argument("--counts-per-rev", type=int, default=d.counts_per_rev)
    ap.add_argument("--encoder-zero", type=int, default=d.encoder_zero, help="raw count with the link hanging down")
    ap.add_argument("--encoder-direction", type=int, default=d.encoder_direction, choices=(1, -1))
    ap.add_argument("--noise-rad", type=float, default=d.noise_rad, help="angle noise std before quantisation")
    ap.add_argument(
        "--delay-samples",
        type=int,
        default=d.delay_samples,
        help="sample ticks from a set-point's interval to its application (1: the protocol's latch; "
        "0: emulator-only, act on arrival, no actuation delay)",
    )
    ap.add_argument("--loop-us", type=int, default=d.loop_us, help="firmware control-loop period")
    ap.add_argument("--pwm-levels", type=int, default=d.pwm_levels)
    ap.add_argument("--v-max", type=float, default=d.v_max)
    ap.add_argument("--ts", type=float, default=d.ts_us / 1e6, help="sampling period until the host configures one (s)")
    ap.add_argument("--watchdog", type=float, default=d.watchdog_us / 1e6, help="device watchdog until configured (s)")
    ap.add_argument("--alpha0", type=float, default=d.alpha0, help="initial angle (rad)")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--clock-offset-us", type=int, default=0, help="start the device clock here (test u32 wrap)")
    ap.add_argument("--clock-drift-ppm", type=float, default=0.0)
    return ap


def main(argv=None) -> int:
    args = build_arg_parser().parse_args(argv)
    params = EmulatorParams(
        mass_scale=args.mass_scale,
        friction_scale=args.friction_scale,
        plant_overrides=_parse_overrides(args.param),
        counts_per_rev=args.counts_per_rev,
        encoder_zero=args.encoder_zero,
        encoder_direction=args.encoder_direction,
        noise_rad=args.noise_rad,
        delay_samples=args.delay_samples,
        loop_us=args.loop_us,
        pwm_levels=args.pwm_levels,
        v_max=args.v_max,
        ts_us=int(round(args.ts * 1e6)),
        watchdog_us=int(round(args.watchdog * 1e6)),
        seed=args.seed,
        clock_offset_us=args.clock_offset_us,
        clock_drift_ppm=args.clock_drift_ppm,
        alpha0=args.alpha0,
    )
    try:
        device = EmulatedDevice(params)
    except ValueError as exc:
        print(f"emulator: {exc}", file=sys.stderr)
        return 2
    side = args.side_channel or f"/tmp/symrl_emulator_{os.getpid()}.sock"
    io = EmulatorIO(device, side, args.link)

    def stop(signum, _frame):
        io.running = False

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    io._announce("ready")
    try:
        io.run()
    finally:
        io.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
