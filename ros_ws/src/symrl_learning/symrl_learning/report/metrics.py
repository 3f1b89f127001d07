"""Figures of a closed-loop run: reach-and-stay time, steady-state error, hopping. No ROS.

For tracking plants (arm, pendulum): the time after which the output stays
within ``tolerance`` of the reference to the end of the run, the steady-state
error, and the cumulative reward (the sum of rho over the run, undiscounted).
For the hopper: whether it keeps hopping (the foot clears ``hop_height`` in
every whole second of the run's second half).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

HOP_HEIGHT = 0.05  # m


@dataclass
class StartResult:
    initial_state: list
    settle_time: float | None  # first t after which |y - ref| < tol to the end; None: never
    steady_state_error: float  # mean |y - ref| over the last fifth of the run
    cumulative_reward: float  # sum of rho over the run (undiscounted)
    reached: bool  # tracking: settled within reach_within_s; hopper: keeps hopping
    baseline_reward: float | None = None  # the plant's heuristic (hopper: eq. 13) from the same start

    def to_dict(self):
        return asdict(self)


def settle_time(t: np.ndarray, error: np.ndarray, tolerance: float) -> float | None:
    """First t after which |error| < tolerance to the end of the run; None: never."""
    outside = np.flatnonzero(np.abs(error) >= tolerance)
    if len(outside) == 0:
        return 0.0
    if outside[-1] == len(error) - 1:
        return None
    return float(t[outside[-1] + 1])


def steady_state_error(error: np.ndarray) -> float:
    """Mean |error| over the last fifth of the run."""
    err = np.abs(error)
    return float(err[-max(1, len(err) // 5):].mean())


def keeps_hopping(foot: np.ndarray, ts: float, height: float = HOP_HEIGHT) -> bool:
    """The foot clears ``height`` in every whole second of the run's second half."""
    per_s = int(round(1.0 / ts))
    half = len(foot) // 2
    windows = [foot[i : i + per_s] for i in range(half, len(foot) - per_s + 1, per_s)]
    return bool(windows) and all(w.max() > height for w in windows)
