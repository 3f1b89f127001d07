"""Device time on the host: u32 unwrapping, clock mapping, latency and rate figures."""

from __future__ import annotations

from collections import deque


class DeviceClock:
    """Maps the device's u32 microsecond timestamps onto the host's monotonic clock.

    The host cannot see the device clock, only when its frames arrive. The
    offset host - device is estimated from the fastest frame: the minimum of
    (rx_ns - device_ns) over the frames seen, allowed to creep up by
    `creep_ppm` so that a device crystal slower than the host's is followed.
    The estimated sampling instant is therefore late by the minimum transport
    delay (serial transfer plus the device's own send delay), which no host
    can measure without a shared clock.
    """

    def __init__(self, creep_ppm: float = 100.0):
        self.creep = creep_ppm * 1e-6
        self.reset()

    def reset(self) -> None:
        self._last32: int | None = None
        self._t64 = 0
        self._offset_ns: float | None = None
        self._last_rx_ns: int | None = None
        self.backwards = 0

    def unwrap(self, t32: int) -> int:
        """Device time in us, continuous across the 2**32 wrap (about every 71.6 min)."""
        if self._last32 is None:
            self._t64 = t32
        else:
            delta = (t32 - self._last32) & 0xFFFFFFFF
            if delta >= 1 << 31:  # a step backwards: keep it signed
                delta -= 1 << 32
                self.backwards += 1
            self._t64 += delta
        self._last32 = t32
        return self._t64

    def observe(self, t64_us: int, rx_ns: int) -> int:
        """Record a frame stamped t64_us that arrived at rx_ns; the sampling
        instant estimated on the host clock (ns)."""
        sample_offset = rx_ns - t64_us * 1000
        if self._offset_ns is None:
            self._offset_ns = float(sample_offset)
        else:
            self._offset_ns = min(self._offset_ns + self.creep * (rx_ns - self._last_rx_ns), float(sample_offset))
        self._last_rx_ns = rx_ns
        return self.to_host(t64_us)

    def to_host(self, t64_us: int) -> int:
        if self._offset_ns is None:
            raise RuntimeError("DeviceClock.to_host before any frame was observed")
        return int(t64_us * 1000 + self._offset_ns)


class LatencyWindow:
    """The last `size` latencies, with percentiles."""

    def __init__(self, size: int = 1200):
        self._values: deque[float] = deque(maxlen=size)

    def add(self, seconds: float) -> None:
        self._values.append(seconds)

    def __len__(self) -> int:
        return len(self._values)

    def percentile(self, q: float) -> float | None:
        if not self._values:
            return None
        data = sorted(self._values)
        # Nearest-rank: the smallest value with at least q% of the data at or below it.
        rank = max(1, -(-len(data) * q // 100))
        return data[int(rank) - 1]

    def max(self) -> float | None:
        return max(self._values) if self._values else None

    def clear(self) -> None:
        self._values.clear()


class RateMeter:
    """Events per second between successive reads."""

    def __init__(self, now_ns: int):
        self._count = 0
        self._since_ns = now_ns

    def tick(self, n: int = 1) -> None:
        self._count += n

    def read(self, now_ns: int) -> float:
        dt = (now_ns - self._since_ns) / 1e9
        rate = self._count / dt if dt > 0 else 0.0
        self._count = 0
        self._since_ns = now_ns
        return rate
