"""Progress bars for long work (tqdm). No ROS.

On a terminal the bar is redrawn in place; elsewhere (CI logs, pipes) tqdm
writes at most every ``NON_TTY_INTERVAL_S`` seconds and at the end, so logs
stay short. tqdm gives the rate and the time left.
"""

from __future__ import annotations

import sys

from tqdm import tqdm

NON_TTY_INTERVAL_S = 10.0


def progress_bar(desc: str, total: int, stream=None) -> tqdm:
    """A bar for ``total`` units of work, on stderr by default."""
    stream = stream if stream is not None else sys.stderr
    tty = hasattr(stream, "isatty") and stream.isatty()
    return tqdm(total=total, desc=desc, file=stream, mininterval=0.1 if tty else NON_TTY_INTERVAL_S,
                dynamic_ncols=tty, ascii=not tty, leave=True)


def fmt_duration(seconds: float) -> str:
    """Seconds as tqdm writes them (mm:ss or h:mm:ss)."""
    return tqdm.format_interval(seconds)
