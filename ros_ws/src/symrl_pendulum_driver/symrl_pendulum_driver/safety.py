"""Host-side safety rules: command gate, host watchdog timing, e-stop latch.

Pure logic without I/O or clocks of its own: DriverCore feeds it times and
measurements and acts on the answers (sends 0 V, ESTOP, ...).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Limits:
    u_min: float = -5.0
    u_max: float = 5.0
    max_velocity: float = 60.0  # rad/s, |alpha_dot| above this trips the e-stop
    alpha_min: float = -math.inf  # rad, outside [alpha_min, alpha_max] trips the e-stop
    alpha_max: float = math.inf

    def __post_init__(self):
        if not (math.isfinite(self.u_min) and math.isfinite(self.u_max) and self.u_min <= 0.0 <= self.u_max):
            raise ValueError(f"voltage limits must be finite and contain 0, got [{self.u_min}, {self.u_max}]")
        if not self.max_velocity > 0:
            raise ValueError(f"max_velocity must be positive, got {self.max_velocity}")
        if not self.alpha_min < self.alpha_max:
            raise ValueError(f"alpha_min must be below alpha_max, got [{self.alpha_min}, {self.alpha_max}]")


@dataclass(frozen=True)
class GateResult:
    accepted: bool
    voltage: float  # what will be sent (clipped); meaningless when refused
    clipped: bool = False
    reason: str = ""


def gate_command(u: float, limits: Limits, estop_reason: str | None) -> GateResult:
    """Refuse non-finite commands and commands under e-stop; clip the rest."""
    try:
        u = float(u)
    except (TypeError, ValueError):
        return GateResult(False, 0.0, reason=f"command {u!r} is not a number")
    if not math.isfinite(u):
        return GateResult(False, 0.0, reason=f"command {u} is not finite")
    if estop_reason is not None:
        return GateResult(False, 0.0, reason=f"e-stop latched ({estop_reason}); call clear_estop")
    v = min(max(u, limits.u_min), limits.u_max)
    return GateResult(True, v, clipped=v != u)


def angle_violation(alpha: float, limits: Limits) -> str | None:
    if not math.isfinite(alpha):
        return f"angle reading {alpha} is not finite"
    if alpha < limits.alpha_min or alpha > limits.alpha_max:
        return f"angle {alpha:.3f} rad outside [{limits.alpha_min}, {limits.alpha_max}]"
    return None


def velocity_violation(velocity: float | None, limits: Limits) -> str | None:
    if velocity is not None and abs(velocity) > limits.max_velocity:
        return f"|velocity| {abs(velocity):.1f} rad/s above max_velocity {limits.max_velocity}"
    return None


def limit_violation(alpha: float, velocity: float | None, limits: Limits) -> str | None:
    """Why (alpha, velocity) must trip the e-stop, or None."""
    return angle_violation(alpha, limits) or velocity_violation(velocity, limits)


class VelocityTrip:
    """Trips after `samples` consecutive over-limit velocities.

    A velocity from one finite difference can spike once without the link
    moving that fast: an encoder glitch, or a pendulum placed by hand (or by the
    emulator's side channel) between two samples. A runaway stays over the limit.
    """

    def __init__(self, samples: int = 2):
        if samples < 1:
            raise ValueError(f"velocity_trip_samples must be >= 1, got {samples}")
        self.samples = samples
        self._count = 0

    def reset(self) -> None:
        self._count = 0

    def check(self, velocity: float | None, limits: Limits) -> str | None:
        reason = velocity_violation(velocity, limits)
        self._count = self._count + 1 if reason else 0
        if reason and self._count >= self.samples:
            return f"{reason} on {self._count} consecutive samples"
        return None


class EstopLatch:
    """Latches on the first reason; only clear() releases it."""

    def __init__(self):
        self.reason: str | None = None
        self.trips = 0

    @property
    def latched(self) -> bool:
        return self.reason is not None

    def trip(self, reason: str) -> bool:
        """Latch; True if this call latched it (it was not latched before)."""
        if self.reason is not None:
            return False
        self.reason = reason
        self.trips += 1
        return True

    def clear(self) -> None:
        self.reason = None


class HostWatchdog:
    """0 V when no valid command has arrived for `timeout_ns`."""

    def __init__(self, timeout_ns: int):
        if timeout_ns <= 0:
            raise ValueError(f"watchdog timeout must be positive, got {timeout_ns} ns")
        self.timeout_ns = timeout_ns
        self.last_ns: int | None = None  # last valid command; None = not armed
        self.trips = 0

    def feed(self, now_ns: int) -> None:
        self.last_ns = now_ns

    def disarm(self) -> None:
        self.last_ns = None

    @property
    def armed(self) -> bool:
        return self.last_ns is not None

    def deadline_ns(self) -> int | None:
        return None if self.last_ns is None else self.last_ns + self.timeout_ns

    def expired(self, now_ns: int) -> bool:
        """True once per silence: the caller must then send 0 V."""
        if self.last_ns is not None and now_ns - self.last_ns >= self.timeout_ns:
            self.last_ns = None
            self.trips += 1
            return True
        return False
