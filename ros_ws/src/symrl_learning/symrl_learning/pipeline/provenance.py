"""Where an artifact came from: the code version. No ROS."""

from __future__ import annotations

import subprocess
from pathlib import Path


def code_version() -> str:
    """``git describe --always --dirty`` of the checkout this code runs from, or "unknown"."""
    try:
        here = Path(__file__).resolve().parent
        return subprocess.run(["git", "-C", str(here), "describe", "--always", "--dirty"],
                              capture_output=True, text=True, timeout=5).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"
