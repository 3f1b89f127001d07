"""Closed-loop evaluation figures of a policy on a plant, and their plots. No ROS.

For tracking plants (arm, pendulum): per initial state the time to reach and
stay within ``tolerance`` of the reference, the steady-state error, and the
cumulative reward (the sum of rho over the run, undiscounted). For the hopper:
whether it keeps hopping (the foot clears ``hop_height`` in every second of
the run's second half) and the same reward, beside the eq. (13) heuristic.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from symrl_learning.closed_loop import Run, metrics, run_physical, run_rewards
from symrl_learning.greedy import GreedyPolicy
from symrl_plants.heuristics import hopper_heuristic

HOP_HEIGHT = 0.05  # m


@dataclass
class StartResult:
    initial_state: list
    settle_time: float | None
    steady_state_error: float
    cumulative_reward: float
    reached: bool  # tracking: settled within reach_within_s; hopper: keeps hopping
    heuristic_reward: float | None = None

    def to_dict(self):
        return asdict(self)


def keeps_hopping(run: Run, foot_index: int, ts: float, height: float = HOP_HEIGHT) -> bool:
    """The foot clears ``height`` in every whole second of the run's second half."""
    foot = run.y[:, foot_index]
    per_s = int(round(1.0 / ts))
    half = len(foot) // 2
    windows = [foot[i : i + per_s] for i in range(half, len(foot) - per_s + 1, per_s)]
    return bool(windows) and all(w.max() > height for w in windows)


def heuristic_run(plant, x0, n_steps: int) -> Run:
    """The hopper under eq. (13), for comparison."""
    x = plant.check_state(x0)
    ys, us, states = [plant.output(x)], [], [x]
    i = list(plant.output_names).index("y1")
    for _ in range(n_steps):
        prev = ys[-2][i] if len(ys) > 1 else ys[-1][i]
        u = hopper_heuristic(ys[-1][i], prev)
        x = plant.step(x, u)
        ys.append(plant.output(x))
        us.append(u)
        states.append(x)
    return Run(np.arange(n_steps + 1) * plant.ts, np.array(ys), np.array(us), np.array(states))


def evaluate_starts(
    plant,
    policy: GreedyPolicy,
    starts,
    duration_s: float,
    tolerance: float = 0.1,
    reach_within_s: float = 5.0,
    refine: bool = False,
    safe_u: float = 0.0,
    plant_delay: int = 0,
) -> tuple[list[StartResult], list[Run]]:
    """The pure engine: the policy on the physical dynamics from each start."""
    spec = policy.reward.spec
    out_i = policy.reward.output_index
    n = int(round(duration_s / plant.ts))
    results, runs = [], []
    for x0 in starts:
        run = run_physical(plant, policy, x0, n, safe_u, refine, plant_delay)
        m = metrics(run, out_i, spec.reference, tolerance, run_rewards(policy, run))
        if plant.name == "hopper":
            heur = heuristic_run(plant, x0, n)
            ok = keeps_hopping(run, out_i, plant.ts)
            heur_reward = float(np.sum(run_rewards(policy, heur)))
        else:
            ok = m.settle_time is not None and m.settle_time <= reach_within_s
            heur_reward = None
        results.append(StartResult(list(map(float, x0)), m.settle_time, m.steady_state_error,
                                   m.cumulative_reward, ok, heur_reward))
        runs.append(run)
    return results, runs


def plot_runs(path, runs, names, reference=None, output_index=0, title="", u_label="u"):
    """Outputs (and the reference) over time, the control input in a bottom panel (Figs. 4, 7, 8)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, axu) = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5), gridspec_kw={"height_ratios": [3, 1]})
    for label, run in runs:
        for j, name in enumerate(names):
            ax.plot(run.t, run.y[:, j], lw=1.2, label=f"{name} {label}".strip())
        axu.step(run.t[:-1], run.u, where="post", lw=0.8)
    if reference is not None:
        ax.axhline(reference, ls="--", color="k", lw=1, label="reference")
    ax.set_ylabel(", ".join(names))
    ax.set_title(title)
    if len(runs) * len(names) <= 8:
        ax.legend(fontsize=7, loc="best")
    axu.set_ylabel(u_label)
    axu.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
