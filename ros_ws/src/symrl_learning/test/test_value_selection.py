"""Selection of one V-function (pipeline/value_search): by reward, and with ``selection.check_top`` by starts
reached on the model first. The two V-functions are real: the kept pair of data/limit_cycle/ (an online run's
running policy and the candidate that chattered about the reference, 0 of 16 starts on the plant)."""

import json
from dataclasses import replace
from pathlib import Path

from symrl_learning.io.learn_config import load_config
from symrl_learning.io.policy_file import load_policy
from symrl_learning.pipeline.value_search import Candidate, check_top, select, symbolic_score

HERE = Path(__file__).resolve().parent
DATA = HERE / "data" / "limit_cycle"


def test_check_top_selects_the_v_that_reaches_the_starts_over_the_one_with_more_reward():
    cfg = load_config(HERE.parent / "config" / "learn_arm.yaml", "small")
    candidate = load_policy(DATA / "candidate.json").policy
    model = candidate.model  # both V-functions judged on the candidate's model, as one learn's table is
    chattering = json.loads((DATA / "candidate.json").read_text())["value"]
    steady = json.loads((DATA / "current.json").read_text())["value"]
    steady_policy = replace(candidate, value=load_policy(DATA / "current.json").policy.value)
    sel = cfg.selection
    scores = [symbolic_score(candidate, sel.initial_outputs, sel.horizon),
              symbolic_score(steady_policy, sel.initial_outputs, sel.horizon)]
    table, best = select({0: [(1, scores[0], chattering)], 1: [(1, scores[1], steady)]})
    assert best == 0 and table[1] == Candidate(1, 1, scores[1], steady)  # the reward prefers the chattering V
    best, checked = check_top(cfg, model, table, 2)
    assert best == 1  # the starts check does not
    (i0, n0), (i1, n1) = checked
    assert (i0, i1) == (0, 1) and n0 <= 2 and n1 >= 14  # measured: 0 and 16 of 16
    assert check_top(cfg, model, table, 1) == (0, [(0, n0)])  # only the best by reward checked: it stays


def test_check_top_passes_over_v0_zero_among_the_best_by_reward():
    """V_0 = 0 has no expression; among the k best by reward it is passed over, not a crash after value iteration
    (a run's first candidate scored higher than its iterations on a tiny budget)."""
    cfg = load_config(HERE.parent / "config" / "learn_arm.yaml", "small")
    candidate = load_policy(DATA / "candidate.json").policy
    value = json.loads((DATA / "current.json").read_text())["value"]
    table = [Candidate(0, 0, 1.0, {"kind": "zero"}),
             Candidate(0, 1, symbolic_score(candidate, cfg.selection.initial_outputs, cfg.selection.horizon), value)]
    best, checked = check_top(cfg, candidate.model, table, 2)
    assert best == 1 and [i for i, _ in checked] == [1]
