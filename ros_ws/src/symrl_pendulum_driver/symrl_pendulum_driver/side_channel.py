"""Client of the emulator's side channel (a test and demo tool, not the device protocol).

The emulator listens on a Unix stream socket; each request is one JSON object on
one line, each answer one JSON object on one line with ``"ok": true`` or
``"ok": false, "error": "..."``. See the package README for the commands.

From Python::

    from symrl_pendulum_driver.side_channel import SideChannel
    with SideChannel("/tmp/pend.sock") as emu:
        emu.place(-3.14159)
        emu.garbage(200)
        emu.disconnect(seconds=1.0)

From a shell: ``emulator_ctl /tmp/pend.sock place alpha=-3.14159``.
"""

from __future__ import annotations

import json
import socket
import sys


class SideChannelError(RuntimeError):
    """The emulator refused a request, or could not be reached."""


class SideChannel:
    def __init__(self, path: str, timeout: float = 2.0):
        self.path = path
        self.timeout = timeout
        self._sock: socket.socket | None = None
        self._buf = b""

    def __enter__(self) -> "SideChannel":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _connect(self) -> socket.socket:
        if self._sock is None:
            sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            sock.settimeout(self.timeout)
            try:
                sock.connect(self.path)
            except OSError as exc:
                sock.close()
                raise SideChannelError(f"cannot reach the emulator's side channel at {self.path}: {exc}") from exc
            self._sock = sock
        return self._sock

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def request(self, cmd: str, **args) -> dict:
        sock = self._connect()
        try:
            sock.sendall((json.dumps(dict(cmd=cmd, **args)) + "\n").encode())
            while b"\n" not in self._buf:
                chunk = sock.recv(65536)
                if not chunk:
                    raise SideChannelError(f"emulator closed the side channel during {cmd!r}")
                self._buf += chunk
        except OSError as exc:
            self.close()
            raise SideChannelError(f"side channel {self.path}: {cmd!r} failed: {exc}") from exc
        line, _, self._buf = self._buf.partition(b"\n")
        reply = json.loads(line)
        if not reply.pop("ok", False):
            raise SideChannelError(f"emulator refused {cmd!r}: {reply.get('error')}")
        return reply

    # One method per command, so a typo fails at once.
    def status(self) -> dict:
        return self.request("status")

    def place(self, alpha: float, alpha_dot: float = 0.0, hold_s: float = 0.0) -> dict:
        return self.request("place", alpha=alpha, alpha_dot=alpha_dot, hold_s=hold_s)

    def garbage(self, n: int = 64, hex: str | None = None) -> dict:
        return self.request("garbage", hex=hex) if hex is not None else self.request("garbage", n=n)

    def drop(self, n: int = 1) -> dict:
        return self.request("drop", n=n)

    def corrupt(self, n: int = 1) -> dict:
        return self.request("corrupt", n=n)

    def truncate(self, n: int = 1) -> dict:
        return self.request("truncate", n=n)

    def disconnect(self, seconds: float | None = None) -> dict:
        return self.request("disconnect", seconds=seconds)

    def connect(self) -> dict:
        return self.request("connect")

    def fault(self, on: bool = True) -> dict:
        return self.request("fault", on=on)

    def button(self, pressed: bool = True) -> dict:
        return self.request("button", pressed=pressed)

    def history(self, n: int = 64) -> dict:
        return self.request("history", n=n)

    def quit(self) -> dict:
        return self.request("quit")


def _value(text: str):
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    if text in ("true", "false"):
        return text == "true"
    if text in ("null", "none"):
        return None
    return text


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) < 2:
        print(
            "usage: emulator_ctl SOCKET COMMAND [NAME=VALUE ...]\n"
            "commands: status place garbage drop corrupt truncate disconnect connect fault button history quit",
            file=sys.stderr,
        )
        return 2
    path, cmd, *rest = argv
    args = {}
    for item in rest:
        name, sep, value = item.partition("=")
        if not sep:
            print(f"emulator_ctl: expected NAME=VALUE, got {item!r}", file=sys.stderr)
            return 2
        args[name] = _value(value)
    try:
        with SideChannel(path) as emu:
            print(json.dumps(emu.request(cmd, **args), indent=1))
    except SideChannelError as exc:
        print(f"emulator_ctl: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
