"""Progress lines for long work: done/total, a figure of merit, time left. No ROS.

On a terminal the line is redrawn in place; elsewhere (CI logs, pipes) a line is
printed at most every ``every_s`` seconds and at the end, so logs stay short.
"""

from __future__ import annotations

import sys
import time


def fmt_duration(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "?"
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"


class Progress:
    def __init__(self, label: str, total: int, stream=None, every_s: float = 10.0, width: int = 24):
        self.label = label
        self.total = max(int(total), 1)
        self.stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every_s = every_s
        self.width = width
        self.t0 = time.monotonic()
        self.last_print = -float("inf")
        self.done = 0

    def update(self, done: int, note: str = "") -> None:
        self.done = done
        now = time.monotonic()
        final = done >= self.total
        if not (self.tty or final or now - self.last_print >= self.every_s):
            return
        self.last_print = now
        elapsed = now - self.t0
        left = elapsed / done * (self.total - done) if done else float("nan")
        filled = int(self.width * done / self.total)
        bar = "#" * filled + "-" * (self.width - filled)
        line = (f"[{self.label}] [{bar}] {done}/{self.total}  {note}  "
                f"elapsed {fmt_duration(elapsed)}, left {fmt_duration(left) if not final else '0s'}")
        if self.tty:
            self.stream.write("\r\x1b[2K" + line + ("\n" if final else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
