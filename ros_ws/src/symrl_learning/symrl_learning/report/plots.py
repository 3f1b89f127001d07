"""Plots of the reports (matplotlib, no screen). No ROS."""

from __future__ import annotations

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_runs(path, runs, names, reference=None, title="", u_label="u"):
    """Outputs (and the reference) over time, the control input in a bottom panel (Figs. 4, 7, 8).

    runs: (label, t (N+1,), y (N+1, n_out), u (N,)) tuples.
    """
    plt = _pyplot()
    fig, (ax, axu) = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5), gridspec_kw={"height_ratios": [3, 1]})
    for label, t, y, u in runs:
        for j, name in enumerate(names):
            ax.plot(t, y[:, j], lw=1.2, label=f"{name} {label}".strip())
        axu.step(t[:-1], u, where="post", lw=0.8)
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


def plot_reward_histogram(path, rewards, selected: float, title: str):
    """The distribution of cumulative rewards over all V-functions, the selected one marked."""
    plt = _pyplot()
    rewards = np.asarray(rewards, dtype=float)
    finite = rewards[np.isfinite(rewards)]
    fig, ax = plt.subplots(figsize=(7, 4))
    if len(finite):
        ax.hist(finite, bins=min(50, max(5, len(finite) // 5)))
    ax.axvline(selected, color="r", ls="--", label="selected")
    ax.set_xlabel("cumulative reward on the symbolic model")
    ax.set_ylabel("V-functions")
    ax.set_title(f"{title}: {len(rewards)} V-functions ({len(rewards) - len(finite)} diverged)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
