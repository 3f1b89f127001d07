"""The host side of the device protocol, without ROS: what the driver node adapts.

DriverCore owns the serial port and one reader thread. It does the handshake
and configuration, turns telemetry into calibrated samples, and enforces the
host's safety rules:

- commands are refused when non-finite or under e-stop, and clipped to limits;
- the host watchdog sends 0 V (IMMEDIATE) so that the voltage is 0 within
  watchdog_periods * Ts of the last valid command;
- an angle or velocity limit latches the e-stop (ESTOP to the device at once,
  re-sent each sample until the device confirms) until clear_estop();
- on every telemetry frame the host's current set-point is repeated, so the
  device watchdog trips only when the host itself is gone;
- close() and stop() send SETPOINT 0 V (IMMEDIATE) and STOP, so 0 V is the
  last thing the device is told on every orderly or exceptional exit.

Bad bytes are counted by the parser and skipped; a port that fails (unplugged,
closed) or a device that stops sending makes the link LOST, reported through
on_lost(reason), and nothing more is delivered from it.
"""

from __future__ import annotations

import math
import select
import threading
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import Callable

import serial

from symrl_plants.specs import PENDULUM

from . import protocol as p
from .calibration import Calibration
from .safety import EstopLatch, HostWatchdog, Limits, VelocityTrip, angle_violation, gate_command, limit_violation
from .timing import DeviceClock, LatencyWindow, RateMeter

# The host watchdog sends its 0 V this much before watchdog_periods * Ts have passed, so
# that after the transfer (~1 ms for a SETPOINT at 115200 baud) and the device's control
# loop (at most 5 ms: the protocol asks for 200 Hz or more) the voltage is 0 within N Ts.
HOST_WATCHDOG_LEAD_NS = 10_000_000


def host_watchdog_timeout_ns(config: "DriverConfig") -> int:
    return int(round(config.watchdog_periods * config.ts * 1e9)) - HOST_WATCHDOG_LEAD_NS


class DriverError(RuntimeError):
    """The port or the device is not usable; the message says what and where."""


class LinkState(str, Enum):
    CLOSED = "closed"
    READY = "ready"  # handshake and configuration done, not streaming
    STREAMING = "streaming"
    LOST = "lost"


@dataclass(frozen=True)
class DriverConfig:
    port: str = "/dev/ttyACM0"
    baudrate: int = 115200
    ts: float = PENDULUM.ts  # the rig's facts of record: symrl_plants.specs
    u_min: float = PENDULUM.u_min
    u_max: float = PENDULUM.u_max
    watchdog_periods: int = 2  # host watchdog: 0 V after this many Ts without a Command
    device_watchdog_periods: int = 2  # device watchdog, configured into the device
    counts_per_rev: int = 2000
    zero_offset: int = 0
    direction: int = 1
    wrap: str = "none"
    max_velocity: float = 60.0
    velocity_trip_samples: int = 2  # consecutive over-limit samples that trip the e-stop
    alpha_min: float = -math.inf
    alpha_max: float = math.inf
    handshake_timeout: float = 1.0
    telemetry_timeout: float = 1.0  # streaming and silent this long: the link is lost

    def __post_init__(self):
        if not 0.005 <= self.ts <= 1.0:
            raise ValueError(f"ts must be in [0.005, 1] s, got {self.ts}")
        if self.watchdog_periods < 1 or self.device_watchdog_periods < 1:
            raise ValueError(
                "watchdog_periods and device_watchdog_periods must be >= 1, got "
                f"{self.watchdog_periods} and {self.device_watchdog_periods}"
            )
        if not self.telemetry_timeout > 2 * self.ts:
            raise ValueError(f"telemetry_timeout {self.telemetry_timeout} s must exceed 2 Ts = {2 * self.ts} s")
        if not self.handshake_timeout > 0:
            raise ValueError(f"handshake_timeout must be positive, got {self.handshake_timeout}")
        self.calibration()  # validates counts_per_rev, direction, wrap
        self.limits()
        VelocityTrip(self.velocity_trip_samples)

    def calibration(self) -> Calibration:
        return Calibration(self.counts_per_rev, self.zero_offset, self.direction, self.wrap)

    def limits(self) -> Limits:
        return Limits(self.u_min, self.u_max, self.max_velocity, self.alpha_min, self.alpha_max)


@dataclass(frozen=True)
class DeviceInfo:
    protocol_version: int
    firmware_version: int
    counts_per_rev: int
    v_max: float
    name: str
    config: p.Config  # as the device accepted it


@dataclass(frozen=True)
class Sample:
    step: int  # device sample index since START
    alpha: float  # rad, calibrated
    u_applied: float  # V over the interval that ended at this sample
    flags: int
    count: int
    device_us: int  # device time, unwrapped
    sample_ns: int  # sampling instant estimated on the host monotonic clock
    rx_ns: int  # when its bytes were read
    velocity: float | None  # rad/s by finite difference; None for the first sample
    setpoint_seq: int  # SEQ of the SETPOINT in force at the end of the interval (0xFFFF none)
    lost_before: int  # frames lost on the line just before this one


@dataclass
class CommandResult:
    accepted: bool
    voltage: float = 0.0
    clipped: bool = False
    reason: str = ""
    seq: int | None = None  # SEQ of the SETPOINT sent: telemetry's setpoint_seq names it once in force
    t_ns: int | None = None  # host monotonic time it was accepted (the host watchdog counts from it)


@dataclass
class _Pending:
    match: Callable[[p.Frame, object, "_Pending"], bool]
    event: threading.Event = field(default_factory=threading.Event)
    reply: object = None
    seq: int = -1
    failed: str | None = None


class DriverCore:
    def __init__(
        self,
        config: DriverConfig,
        on_sample: Callable[[Sample], None] | None = None,
        on_lost: Callable[[str], None] | None = None,
        log: Callable[[str, str], None] | None = None,
        monotonic_ns: Callable[[], int] = time.monotonic_ns,
    ):
        self.config = config
        self.calibration = config.calibration()
        self.limits = config.limits()
        self.on_sample = on_sample or (lambda sample: None)
        self.on_lost = on_lost or (lambda reason: None)
        self.log = log or (lambda level, msg: None)
        self.now = monotonic_ns
        self.ts_ns = int(round(config.ts * 1e9))

        self.state = LinkState.CLOSED
        self.lost_reason: str | None = None
        self.device: DeviceInfo | None = None
        self._ser: serial.Serial | None = None
        self._reader: threading.Thread | None = None
        self._stop_reader = threading.Event()
        self._write_lock = threading.Lock()  # one frame at a time on the line
        self._state_lock = threading.RLock()
        self._request_lock = threading.Lock()  # one request awaiting a reply at a time
        self._pending: _Pending | None = None

        self.parser = p.FrameParser()
        self.rx_seq = p.SeqTracker()
        self.tx_seq = p.SeqCounter()
        self.clock = DeviceClock()
        self.estop = EstopLatch()
        self.watchdog = HostWatchdog(host_watchdog_timeout_ns(config))
        self.velocity_trip = VelocityTrip(config.velocity_trip_samples)
        self.latency = LatencyWindow()
        self.rate = RateMeter(self.now())
        self.counters = dict(
            telemetry=0,
            lost_frames=0,
            decode_errors=0,
            unsolicited=0,
            nacks=0,
            commands=0,
            rejected_commands=0,
            clipped_commands=0,
            late_commands=0,
            ignored_commands=0,
            keepalives=0,
            device_watchdog_trips=0,
            device_faults=0,
            estop_resends=0,
            sessions=0,
            disconnects=0,
            publish_errors=0,
        )
        self._setpoint = 0.0  # the host's current set-point (what a keepalive repeats)
        self._prev: tuple[float, int] | None = None  # (alpha, device_us) of the last sample
        self._prev_flags = 0
        self._estop_grace = 0  # telemetry frames to ignore the device's ESTOP flag for
        self._last_rx_ns = 0
        self._last_step = -1
        self.last_sample: Sample | None = None
        self.device_rx_errors = 0
        self.fault_active = False

    # --- lifecycle ------------------------------------------------------------------

    def __enter__(self) -> "DriverCore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()  # on an exception too: 0 V and STOP go out last

    def set_config(self, config: DriverConfig) -> None:
        """New parameters, taken while the port is closed; counters and the e-stop latch stay."""
        if self.state not in (LinkState.CLOSED, LinkState.LOST):
            raise DriverError(f"parameters can change only while closed, not {self.state.value}")
        self.config = config
        self.calibration = config.calibration()
        self.limits = config.limits()
        self.ts_ns = int(round(config.ts * 1e9))
        self.watchdog.timeout_ns = host_watchdog_timeout_ns(config)
        self.velocity_trip = VelocityTrip(config.velocity_trip_samples)

    def open(self) -> DeviceInfo:
        """Open the port, handshake, configure. DriverError says what failed."""
        with self._state_lock:
            if self.state not in (LinkState.CLOSED, LinkState.LOST):
                raise DriverError(f"open() while {self.state.value}")
            self._join_reader()
            self._close_port()
            cfg = self.config
            try:
                ser = serial.Serial(cfg.port, cfg.baudrate, timeout=0, write_timeout=0.5, exclusive=True)
            except (serial.SerialException, OSError, ValueError) as exc:
                raise DriverError(f"cannot open {cfg.port}: {exc}") from exc
            try:
                ser.fileno()
            except Exception:
                ser.close()
                raise DriverError(f"{cfg.port} has no file descriptor; this driver needs a serial device or pty")
            ser.reset_input_buffer()
            self._ser = ser
            self.parser.reset()
            self.rx_seq.reset()
            self.tx_seq.reset()
            self.lost_reason = None
            self.state = LinkState.READY  # provisional: lets the reader run
            self._stop_reader.clear()
            self._reader = threading.Thread(target=self._read_loop, name="pendulum-reader", daemon=True)
            self._reader.start()
        try:
            self.device = self._handshake()
        except Exception:
            self.close()
            raise
        self.counters["sessions"] += 1
        return self.device

    def _handshake(self) -> DeviceInfo:
        cfg = self.config
        tries = 3
        ack = None
        for _ in range(tries):
            ack = self._request(p.MsgType.HELLO, p.Hello().pack(), lambda f, m, _: f.type == p.MsgType.HELLO_ACK, cfg.handshake_timeout / tries)
            if ack is not None:
                break
        if ack is None:
            raise DriverError(f"no HELLO_ACK from {cfg.port} within {cfg.handshake_timeout} s: is a pendulum device on this port?")
        if ack.protocol_version != p.PROTOCOL_VERSION:
            raise DriverError(
                f"device {ack.name!r} on {cfg.port} speaks protocol version {ack.protocol_version}; "
                f"this driver speaks {p.PROTOCOL_VERSION}"
            )
        if ack.counts_per_rev not in (0, cfg.counts_per_rev):
            self.log("warn", f"device reports {ack.counts_per_rev} counts/rev, counts_per_rev parameter is {cfg.counts_per_rev}; using the parameter")
        want = p.Config(
            ts_us=int(round(cfg.ts * 1e6)),
            watchdog_us=int(round(cfg.device_watchdog_periods * cfg.ts * 1e6)),
            u_min=cfg.u_min,
            u_max=cfg.u_max,
        )

        def is_config_reply(f, m, _pending):
            return f.type == p.MsgType.CONFIG_ACK or (f.type == p.MsgType.ACK and m.acked_type == p.MsgType.CONFIG)

        reply = self._request(p.MsgType.CONFIG, want.pack(), is_config_reply, cfg.handshake_timeout)
        if reply is None:
            raise DriverError(f"no answer to CONFIG from {cfg.port} within {cfg.handshake_timeout} s")
        if isinstance(reply, p.Ack):
            raise DriverError(f"device on {cfg.port} refused CONFIG {want}: {_result_name(reply.result)}")
        if reply.ts_us != want.ts_us:
            raise DriverError(f"device on {cfg.port} can sample at Ts={reply.ts_us / 1e6} s, not the requested {cfg.ts} s")
        if (reply.u_min, reply.u_max) != (want.u_min, want.u_max):
            self.log("warn", f"device limits voltage to [{reply.u_min}, {reply.u_max}] V (asked [{want.u_min}, {want.u_max}])")
            self.limits = Limits(
                max(self.limits.u_min, reply.u_min),
                min(self.limits.u_max, reply.u_max),
                self.limits.max_velocity,
                self.limits.alpha_min,
                self.limits.alpha_max,
            )
        return DeviceInfo(ack.protocol_version, ack.firmware_version, ack.counts_per_rev, ack.v_max, ack.name, reply)

    def start(self) -> None:
        """Start streaming: telemetry from sample 0, commands accepted."""
        if self.state != LinkState.READY:
            raise DriverError(f"start() while {self.state.value}")
        ack = self._request(p.MsgType.START, b"", self._ack_of(p.MsgType.START), self.config.handshake_timeout)
        if ack is None:
            raise DriverError(f"no ACK to START from {self.config.port}")
        if ack.result != p.Result.OK:
            raise DriverError(f"device refused START: {_result_name(ack.result)}")

    def stop(self) -> None:
        """0 V and stop streaming; the port stays open."""
        with self._state_lock:
            if self.state != LinkState.STREAMING:
                return
            self.state = LinkState.READY
            self.watchdog.disarm()
            self._setpoint = 0.0
        self._send_zero()
        ack = self._request(p.MsgType.STOP, b"", self._ack_of(p.MsgType.STOP), self.config.handshake_timeout)
        if ack is None and self.state != LinkState.LOST:
            raise DriverError(f"no ACK to STOP from {self.config.port}")

    def close(self) -> None:
        """0 V, STOP, close the port. Safe to call in any state, more than once."""
        with self._state_lock:
            was = self.state
            if self._ser is not None and was not in (LinkState.LOST, LinkState.CLOSED):
                # Best effort without waiting: the last frames on the line say 0 V.
                try:
                    with self._write_lock:
                        self._write_frame(p.MsgType.SETPOINT, p.Setpoint(0.0, p.SetpointMode.IMMEDIATE).pack())
                        self._write_frame(p.MsgType.STOP, b"")
                        self._ser.flush()
                except Exception as exc:
                    self.log("warn", f"could not send 0 V/STOP while closing {self.config.port}: {exc}")
            self.state = LinkState.CLOSED
            self.watchdog.disarm()
            self._setpoint = 0.0
        self._join_reader()
        self._close_port()
        self._fail_pending("port closed")

    def _join_reader(self) -> None:
        self._stop_reader.set()
        reader = self._reader
        if reader is not None and reader is not threading.current_thread():
            reader.join(timeout=2.0)
        self._reader = None

    def _close_port(self) -> None:
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except Exception:
                pass

    # --- commands and e-stop ------------------------------------------------------------

    def command(self, u: float, step: int | None = None) -> CommandResult:
        """A voltage request from the controller."""
        if self.state != LinkState.STREAMING:
            self.counters["ignored_commands"] += 1
            return CommandResult(False, reason=f"device not streaming ({self.state.value})")
        gate = gate_command(u, self.limits, self.estop.reason)
        if not gate.accepted:
            self.counters["rejected_commands"] += 1
            return CommandResult(False, reason=gate.reason)
        self.counters["commands"] += 1
        if gate.clipped:
            self.counters["clipped_commands"] += 1
        if step is not None and step < self._last_step:
            self.counters["late_commands"] += 1
        with self._state_lock:
            self._setpoint = gate.voltage
            fed = self.now()
            self.watchdog.feed(fed)
        seq = self._send_setpoint(gate.voltage, p.SetpointMode.LATCHED)
        if seq is None:
            return CommandResult(False, reason=f"device link lost ({self.lost_reason})")
        return CommandResult(True, gate.voltage, gate.clipped, seq=seq, t_ns=fed)

    def trip_estop(self, reason: str) -> bool:
        """Latch the e-stop and tell the device at once. True if newly latched."""
        with self._state_lock:
            newly = self.estop.trip(reason)
            self._setpoint = 0.0
            self.watchdog.disarm()
            if newly:
                # The device acts on ESTOP at its next loop tick; the frame in
                # flight may predate that, so do not take its missing flag as a loss.
                self._estop_grace = max(self._estop_grace, 1)
        if newly:
            self.log("error", f"E-STOP: {reason}")
        if self.state in (LinkState.READY, LinkState.STREAMING):
            self._send(p.MsgType.ESTOP, b"")
        return newly

    def clear_estop(self) -> tuple[bool, str]:
        """Release the latch if the device agrees and the limits hold on fresh data."""
        if not self.estop.latched:
            return True, "e-stop was not latched"
        if self.state != LinkState.STREAMING:
            return False, f"cannot clear the e-stop while the device is {self.state.value}: the limits must be checked on live measurements"
        last = self.last_sample
        if last is None or self.now() - last.rx_ns > 3 * self.ts_ns:
            return False, "cannot clear the e-stop: no fresh measurement"
        still = limit_violation(last.alpha, last.velocity, self.limits)
        if still is not None:
            return False, f"cannot clear the e-stop: {still}"
        ack = self._request(p.MsgType.CLEAR_ESTOP, b"", self._ack_of(p.MsgType.CLEAR_ESTOP), self.config.handshake_timeout)
        if ack is None:
            return False, "no ACK to CLEAR_ESTOP from the device"
        if ack.result != p.Result.OK:
            return False, f"device refused CLEAR_ESTOP: {_result_name(ack.result)}"
        with self._state_lock:
            reason = self.estop.reason
            self.estop.clear()
            self._setpoint = 0.0
            self.watchdog.disarm()
            # The frame in flight still carries the flag for the interval before the clear.
            self._estop_grace = 2
        self.log("info", f"e-stop cleared (was: {reason})")
        return True, f"e-stop cleared (was: {reason})"

    # --- sending ---------------------------------------------------------------------------

    def _write_frame(self, msg_type: int, payload: bytes, pending: _Pending | None = None) -> int:
        """Caller holds _write_lock."""
        seq = self.tx_seq.next()
        if pending is not None:
            pending.seq = seq
        self._ser.write(p.encode_frame(msg_type, seq, payload))
        return seq

    def _send(self, msg_type: int, payload: bytes, pending: _Pending | None = None) -> int | None:
        """The frame's SEQ once written; None if the link is down."""
        with self._write_lock:
            if self._ser is None or self.state in (LinkState.CLOSED, LinkState.LOST):
                return None
            try:
                return self._write_frame(msg_type, payload, pending)
            except (serial.SerialException, OSError) as exc:
                failure = f"write to {self.config.port} failed: {exc}"
        self._lost(failure)
        return None

    def _send_setpoint(self, v: float, mode: int) -> int | None:
        return self._send(p.MsgType.SETPOINT, p.Setpoint(v, mode).pack())

    def _send_zero(self) -> None:
        self._send_setpoint(0.0, p.SetpointMode.IMMEDIATE)

    @staticmethod
    def _ack_of(msg_type: int):
        def match(frame, msg, pending):
            return frame.type == p.MsgType.ACK and msg.acked_type == msg_type and msg.acked_seq == pending.seq

        return match

    def _request(self, msg_type: int, payload: bytes, match, timeout: float):
        """Send and wait for the reply `match` accepts; None on timeout or loss."""
        with self._request_lock:
            pending = _Pending(match)
            self._pending = pending
            try:
                if self._send(msg_type, payload, pending) is None:
                    return None
                pending.event.wait(timeout)
                return pending.reply
            finally:
                self._pending = None

    def _fail_pending(self, why: str) -> None:
        pending = self._pending
        if pending is not None:
            pending.failed = why
            pending.event.set()

    # --- receiving ---------------------------------------------------------------------------

    def _lost(self, reason: str) -> None:
        with self._state_lock:
            if self.state in (LinkState.CLOSED, LinkState.LOST):
                return
            self.state = LinkState.LOST
            self.lost_reason = reason
            self.counters["disconnects"] += 1
            self.watchdog.disarm()
            self._stop_reader.set()
        self._fail_pending(reason)
        self.log("error", f"device link lost: {reason}")
        self.on_lost(reason)

    def _read_loop(self) -> None:
        ser = self._ser
        try:
            fd = ser.fileno()
            while not self._stop_reader.is_set():
                now = self.now()
                timeout = 0.05
                deadline = self.watchdog.deadline_ns()
                if deadline is not None:
                    timeout = min(timeout, max(0.0, (deadline - now) / 1e9))
                readable, _, _ = select.select([fd], [], [], timeout)
                if self._stop_reader.is_set():
                    break
                now = self.now()
                if readable:
                    data = ser.read(4096)
                    for frame in self.parser.feed(data):
                        self._dispatch(frame, now)
                self._check_timers(self.now())
        except (serial.SerialException, OSError, ValueError, TypeError) as exc:
            if not self._stop_reader.is_set():
                self._lost(f"read from {self.config.port} failed: {exc}")
        except Exception as exc:  # a bug here must still leave the rig at 0 V
            self.log("error", f"reader crashed: {exc!r}; sending 0 V")
            try:
                self._send_zero()
            finally:
                self._lost(f"internal error in the reader: {exc!r}")
        finally:
            if self.state == LinkState.LOST:
                # The reader is the only thread reading the port: it closes it on loss,
                # so no other thread ever selects on a closed descriptor.
                self._close_port()

    def _check_timers(self, now: int) -> None:
        if self.state != LinkState.STREAMING:
            return
        if self.watchdog.expired(now):
            with self._state_lock:
                self._setpoint = 0.0
            self._send_zero()
            self.log("warn", f"host watchdog: no valid command for {self.config.watchdog_periods} Ts, 0 V sent")
        if now - self._last_rx_ns > self.config.telemetry_timeout * 1e9:
            self._lost(f"no telemetry from {self.config.port} for {self.config.telemetry_timeout} s")

    def _dispatch(self, frame: p.Frame, now: int) -> None:
        if frame.type == p.MsgType.HELLO_ACK:
            self.rx_seq.reset()  # HELLO restarts the device's numbering at 0
        self.counters["lost_frames"] += self.rx_seq.observe(frame.seq)
        try:
            msg = p.decode(frame)
        except p.ProtocolError as exc:
            self.counters["decode_errors"] += 1
            self.log("warn", f"bad frame from device: {exc}")
            return
        if frame.type == p.MsgType.TELEMETRY:
            if self.state == LinkState.STREAMING:
                self._on_telemetry(msg, now)
            return
        pending = self._pending
        if pending is not None and not pending.event.is_set() and pending.match(frame, msg, pending):
            if frame.type == p.MsgType.ACK and msg.acked_type == p.MsgType.START and msg.result == p.Result.OK:
                self._begin_stream(now)  # before the next frame: sample 0 follows the ACK
            pending.reply = msg
            pending.event.set()
            return
        if frame.type == p.MsgType.ACK:
            if msg.result != p.Result.OK:
                self.counters["nacks"] += 1
                self.log("warn", f"device answered frame type 0x{msg.acked_type:02x} with {_result_name(msg.result)}")
            return  # fire-and-forget ESTOP acks land here
        self.counters["unsolicited"] += 1

    def _begin_stream(self, now: int) -> None:
        with self._state_lock:
            self.state = LinkState.STREAMING
            self.clock.reset()
            self._prev = None
            self.velocity_trip.reset()
            self._prev_flags = 0
            self._setpoint = 0.0
            self._last_rx_ns = now
            self._last_step = -1
            self.last_sample = None
            self.watchdog.disarm()
            self._estop_grace = 0
            latched = self.estop.latched
        if latched:  # a latch outlives a reconnect; a rebooted device has forgotten it
            self._send(p.MsgType.ESTOP, b"")

    def _on_telemetry(self, tel: p.Telemetry, now: int) -> None:
        self.counters["telemetry"] += 1
        self.rate.tick()
        self._last_rx_ns = now
        self.device_rx_errors = tel.rx_errors
        t64 = self.clock.unwrap(tel.t_us)
        sample_ns = self.clock.observe(t64, now)
        alpha = self.calibration.alpha(tel.count)
        velocity = None
        if self._prev is not None and t64 > self._prev[1]:
            velocity = (alpha - self._prev[0]) / ((t64 - self._prev[1]) * 1e-6)
        lost = 0  # lost frames were counted on the seq already; here only for the sample
        if self._prev is not None:
            lost = max(0, tel.sample - self._last_step - 1)
        self._prev = (alpha, t64)
        flags = tel.flags
        if flags & p.Flags.WATCHDOG and not self._prev_flags & p.Flags.WATCHDOG:
            self.counters["device_watchdog_trips"] += 1
        if flags & p.Flags.FAULT and not self._prev_flags & p.Flags.FAULT:
            self.counters["device_faults"] += 1
            self.log("error", "device reports a hardware FAULT: it applies 0 V")
        self.fault_active = bool(flags & p.Flags.FAULT)
        self._prev_flags = flags
        if self._estop_grace > 0:
            self._estop_grace -= 1
        elif flags & p.Flags.ESTOP:
            if not self.estop.latched:
                self.trip_estop("device reported an e-stop (hardware button or firmware)")
        elif self.estop.latched:
            # Latched here but not on the device: our ESTOP was lost on the line.
            self.counters["estop_resends"] += 1
            self._send(p.MsgType.ESTOP, b"")
            self._estop_grace = 1
        violation = angle_violation(alpha, self.limits) or self.velocity_trip.check(velocity, self.limits)
        if violation is not None and not self.estop.latched:
            self.trip_estop(violation)
        sample = Sample(
            step=tel.sample,
            alpha=alpha,
            u_applied=tel.u_applied,
            flags=flags,
            count=tel.count,
            device_us=t64,
            sample_ns=sample_ns,
            rx_ns=now,
            velocity=velocity,
            setpoint_seq=tel.setpoint_seq,
            lost_before=lost,
        )
        self._last_step = tel.sample
        self.last_sample = sample
        if self.state == LinkState.STREAMING:
            # Repeat the current set-point (same value, LATCHED) on every sample, so the
            # device watchdog sees a SETPOINT at least every Ts while this host lives.
            # Before publishing: the controller's answer to this sample must come after it.
            self.counters["keepalives"] += 1
            self._send_setpoint(self._setpoint, p.SetpointMode.LATCHED)
        try:
            self.on_sample(sample)
        except Exception as exc:
            self.counters["publish_errors"] += 1
            if self.counters["publish_errors"] == 1:
                self.log("error", f"delivering a sample failed: {exc!r}")
        self.latency.add((self.now() - sample_ns) / 1e9)

    # --- reporting --------------------------------------------------------------------------------

    def snapshot(self) -> dict:
        """Everything diagnostics report, as plain values."""
        now = self.now()
        stats = self.parser.stats
        dev = self.device
        return dict(
            state=self.state.value,
            lost_reason=self.lost_reason,
            port=self.config.port,
            device=None if dev is None else f"{dev.name} fw {dev.firmware_version} protocol {dev.protocol_version}",
            frame_rate_hz=self.rate.read(now),
            crc_errors=stats.crc_errors,
            length_errors=stats.length_errors,
            garbage_bytes=stats.garbage_bytes,
            lost_frames=self.counters["lost_frames"],
            host_watchdog_trips=self.watchdog.trips,
            estop_latched=self.estop.latched,
            estop_reason=self.estop.reason,
            estop_trips=self.estop.trips,
            fault=self.fault_active,
            latency_p50_ms=_ms(self.latency.percentile(50)),
            latency_p99_ms=_ms(self.latency.percentile(99)),
            latency_max_ms=_ms(self.latency.max()),
            latency_samples=len(self.latency),
            device_rx_errors=self.device_rx_errors,
            u_limits=f"[{self.limits.u_min}, {self.limits.u_max}]",
            **{k: v for k, v in self.counters.items() if k != "lost_frames"},
        )


def _result_name(code: int) -> str:
    try:
        return p.Result(code).name
    except ValueError:
        return f"result {code}"


def _ms(seconds: float | None) -> float | None:
    return None if seconds is None else seconds * 1e3
