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

The firmware and physics are ``EmulatedDevice`` (emulated_device.py, no I/O);
``EmulatorIO`` here binds it to the pty, the socket and the wall clock.
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import select
import signal
import socket
import sys
import time
import tty

import numpy as np

from .emulated_device import EmulatedDevice, EmulatorParams

__all__ = ["EmulatedDevice", "EmulatorIO", "EmulatorParams", "main"]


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
            release = dev.place(float(req["alpha"]), float(req.get("alpha_dot", 0.0)), float(req.get("hold_s", 0.0)))
            return dict(alpha=float(dev.state[0]), alpha_dot=float(dev.state[1]), release_step=release)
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
