"""The paper's figures, for the reports to print beside ours (Derner et al., section III)."""

from __future__ import annotations

from symrl_plants.specs import spec_of

# Model validation RMSE (best, median over 30 runs) and the selected V-function's
# cumulative reward (best, median over all V-functions), per plant; the reward is a sum over
# reward_horizon steps from the paper's starts (as the paper's configs select), so it stands
# beside ours only at that horizon.
PAPER = {
    "arm": {"model_rmse": {"alpha": (4.43e-3, 1.02e-2)}, "reward": (-25.0, -729.0), "reward_horizon": 100},
    "hopper": {"model_rmse": {"y1": (2.30e-6, 2.40e-6), "y2": (5.55e-6, 1.11e-4)}, "reward": (-3.79e3, -3.95e3),
               "reward_horizon": 1000},
    "pendulum": {"model_rmse": {"alpha": (3.96e-3, 5.14e-3)}, "reward": (-28.3, -869.0), "reward_horizon": 100},
}

# What the paper claims of the selected policy on the physical model.
CLAIM = {
    "arm": "reaches pi/4 (|alpha - pi/4| < 0.1 rad, and stays) within 5 s from all 16 starts",
    "hopper": "keeps hopping (from the default state and from a ground-contact start)",
}

# The paper's task per plant: the tracked output and its reference (eqs. 12, 15), with the plant's
# action set (its spec's).
TASK = {"arm": ("alpha", 0.7853981633974483), "hopper": ("y2", 2.0), "pendulum": ("alpha", 0.7853981633974483)}


def is_paper_task(plant: str, reward, actions) -> bool:
    """Whether a reward (a QuadraticReward) and action set are the paper's task on ``plant``: only then
    do the paper's figures and claim stand beside ours (a swing-up on the arm is another task)."""
    task, spec = TASK.get(plant), spec_of(plant)
    if task is None or spec is None:
        return False
    output, reference = task
    return (reward.output == output and abs(reward.reference - reference) < 1e-9
            and tuple(float(a) for a in actions) == spec.actions)
