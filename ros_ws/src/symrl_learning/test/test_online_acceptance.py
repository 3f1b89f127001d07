"""The online learner's acceptance rule (pipeline/online.accept) against a candidate that chatters in a
limit cycle about the reference: kept from a real online run (data/limit_cycle/README.md), where it was
swapped in on its selection reward and reached 0 of 16 starts on the plant."""

from pathlib import Path

import pytest

from symrl_learning.io.learn_config import load_config
from symrl_learning.io.policy_file import load_policy
from symrl_learning.pipeline.online import accept
from symrl_learning.pipeline.value_search import reached_on_model, symbolic_score

HERE = Path(__file__).resolve().parent
CONFIG = HERE.parent / "config" / "learn_arm.yaml"
DATA = HERE / "data" / "limit_cycle"


@pytest.fixture(scope="module")
def pair():
    return load_config(CONFIG, "small"), load_policy(DATA / "current.json"), load_policy(DATA / "candidate.json")


def test_the_model_check_sees_the_limit_cycle_the_selection_reward_does_not(pair):
    cfg, current, candidate = pair
    model = candidate.policy.model  # the new model: the candidate's own
    reward = symbolic_score(candidate.policy, cfg.selection.initial_outputs, cfg.selection.horizon)
    cur_reward = symbolic_score(current.policy, cfg.selection.initial_outputs, cfg.selection.horizon,
                                plant_model=model)
    assert reward > cur_reward  # the selection reward prefers the candidate
    reached, cur_reached = reached_on_model(cfg, candidate.policy, model), reached_on_model(cfg, current.policy, model)
    assert reached <= 2 and cur_reached >= 14  # measured: 0 and 16 of 16
    figures = {"candidate_reward": reward, "candidate_rmse_held_out": 1.66e-3, "current_reward": cur_reward,
               "current_rmse_held_out": 2.96e-3}  # the run's held-out errors
    assert accept(figures)[0]  # the rule before the model check let it in
    ok, why = accept(dict(figures, candidate_reached_on_new=reached, current_reached_on_new=cur_reached,
                          model_check_starts=len(cfg.selection.initial_outputs)))
    assert not ok and f"from {reached} of 16 starts, the current policy from {cur_reached}" in why


def test_a_candidate_that_reaches_as_many_starts_passes_the_model_check(pair):
    cfg, current, _ = pair
    model = current.policy.model
    n = reached_on_model(cfg, current.policy, model)
    figures = {"candidate_reward": -70.0, "candidate_rmse_held_out": 1e-3, "current_reward": -71.0,
               "current_rmse_held_out": 2e-3, "candidate_reached_on_new": n, "current_reached_on_new": n}
    ok, why = accept(figures)
    assert ok and f"starts reached {n} >= {n}" in why
