"""Progress bars for long work (tqdm), and the handler that shows the library's log. No ROS.

The library logs through ``logging`` (one logger per module, under ``symrl_learning``) and adds no
handler; a command line chooses one with ``log_to_stderr`` (learn, the online relearn, the demos).

On a terminal the bar is redrawn in place; elsewhere (CI logs, pipes) tqdm
writes at most every ``NON_TTY_INTERVAL_S`` seconds and at the end, so logs
stay short. tqdm gives the rate and the time left.
"""

from __future__ import annotations

import logging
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


class _Tagged(logging.Formatter):
    """``[tag] message``, with the level before the message from warnings up."""

    def __init__(self, tag: str):
        super().__init__()
        self.tag = tag

    def format(self, record: logging.LogRecord) -> str:
        level = f"{record.levelname}: " if record.levelno >= logging.WARNING else ""
        return f"[{self.tag}] {level}{record.getMessage()}"


class _Stderr(logging.StreamHandler):
    """A handler on whatever sys.stderr is when it writes (a test's capture, a redirected stream)."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, _value):
        pass


def log_to_stderr(tag: str, level: int = logging.INFO) -> logging.Handler:
    """Show symrl_learning's log on stderr as ``[tag] ...`` lines (once per process: a second call
    replaces the handler)."""
    logger = logging.getLogger("symrl_learning")
    for old in [h for h in logger.handlers if isinstance(h.formatter, _Tagged)]:
        logger.removeHandler(old)
    handler = _Stderr()
    handler.setFormatter(_Tagged(tag))
    logger.addHandler(handler)
    logger.setLevel(level)
    return handler
