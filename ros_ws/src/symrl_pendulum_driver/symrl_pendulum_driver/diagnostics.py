"""What the driver's /diagnostics status says, from a DriverCore snapshot (no ROS)."""

from __future__ import annotations

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels


class DiagnosticsReporter:
    """Level and message for each ~1 Hz report; warns on errors new since the last one."""

    WATCHED = ("crc_errors", "length_errors", "lost_frames", "decode_errors", "garbage_bytes")

    def __init__(self, expected_rate_hz: float):
        self.expected_rate_hz = expected_rate_hz
        self._last: dict | None = None

    def report(self, snap: dict, lifecycle: str, error: str | None) -> tuple[int, str]:
        """`lifecycle`: the node's state label; `error`: why the link is down, if it is."""
        last, self._last = self._last, snap
        if error is not None:
            return ERROR, f"{lifecycle}: {error}"
        if snap.get("state") == "lost":  # before the node has acted on it
            return ERROR, f"{lifecycle}: device lost: {snap.get('lost_reason')}"
        if snap.get("fault"):
            return ERROR, "device reports a hardware fault; it applies 0 V"
        if snap.get("estop_latched"):
            return WARN, f"e-stop latched: {snap.get('estop_reason')}; call clear_estop"
        if snap.get("state") != "streaming":
            return OK, f"{lifecycle}, device {snap.get('state')}"
        news = []
        if last is not None:
            for key in self.WATCHED:
                delta = snap.get(key, 0) - last.get(key, 0)
                if delta > 0:
                    news.append(f"{delta} {key.replace('_', ' ')}")
        rate = snap.get("frame_rate_hz") or 0.0
        if last is not None and last.get("state") == "streaming" and rate < 0.9 * self.expected_rate_hz:
            news.append(f"frame rate {rate:.1f} Hz below {self.expected_rate_hz:.0f} Hz")
        if news:
            return WARN, "streaming; since last report: " + ", ".join(news)
        return OK, f"streaming at {rate:.1f} Hz"


def key_values(snap: dict) -> list[tuple[str, str]]:
    """The snapshot as diagnostic key/value strings, floats rounded for reading."""
    out = []
    for key, value in snap.items():
        if isinstance(value, float):
            text = f"{value:.3f}"
        elif value is None:
            text = "-"
        else:
            text = str(value)
        out.append((key, text))
    return out
