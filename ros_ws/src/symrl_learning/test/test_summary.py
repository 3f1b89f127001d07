"""summary.md of a learn run: the paper's figures stand beside ours only where they measure the same thing."""

from symrl_learning.report.paper import PAPER
from symrl_learning.report.summary import learn_summary


def summary(horizon: int) -> dict:
    return {
        "name": "hopper", "plant": "hopper", "preset": None, "jobs": 2, "wall_time_s": 60.0,
        "data": {"rows": 3000, "train": 2000, "validation": 1000, "bags": [{}]},
        "model": {"y1": {"best_val_rmse": 2e-6, "median_val_rmse": 3e-6, "runs": 30},
                  "y2": {"best_val_rmse": 6e-6, "median_val_rmse": 9e-5, "runs": 30}},
        "selection": {"cumulative_reward": -3750.0, "median_reward": -3900.0, "n_value_functions": 3030,
                      "run": 6, "iteration": 90, "horizon_steps": horizon, "definition": "Cumulative reward: ..."},
        "paper": PAPER["hopper"],
    }


def test_the_papers_reward_stands_beside_ours_only_over_its_horizon():
    at_paper = learn_summary(summary(PAPER["hopper"]["reward_horizon"]))
    reward_row = next(line for line in at_paper.splitlines() if line.startswith("| reward"))
    assert "-3790" in reward_row and "-3950" in reward_row
    longer = learn_summary(summary(5000))  # a sum over 10 s: no comparison with the paper's 2 s
    reward_row = next(line for line in longer.splitlines() if line.startswith("| reward"))
    assert "-3790" not in reward_row and "-3750" in reward_row
    assert "2.3e-06" in longer  # the model's figures still stand beside the paper's
