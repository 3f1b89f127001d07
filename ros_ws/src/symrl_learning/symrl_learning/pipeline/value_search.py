"""Value iteration runs and the selection of one V-function (sections II, III of the paper). No ROS.

n_r independent runs of symbolic value iteration, each seeded by its index, go
through the executor (parallel/executor.py). Each run scores every V-function
it makes as soon as it is made: its greedy policy is simulated on the symbolic
model from the selection starts (at rest) and the cumulative reward, the mean
over the starts of the undiscounted sum of rho, is its score. Only the score
and the expression are kept, so a worker's memory does not grow with the
iterations. The V-function with the highest score is selected (ties: the
lower run, then the lower iteration).
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from dataclasses import replace

import numpy as np

from symrl_learning.core.policy import GreedyPolicy
from symrl_learning.core.rollout import rewards_along
from symrl_learning.core.value_inputs import ValueFunction, ValueInputs
from symrl_learning.core.vi import controller_returns, return_horizon, transitions, value_iteration
from symrl_learning.io.learn_config import LearnConfig, SearchSettings
from symrl_learning.pipeline.evaluation import BASELINES, evaluate_on_model, run_on_model
from symrl_learning.report.progress import progress_bar
from symrl_learning.sngp.features import normalized_weights
from symrl_learning.sngp.model import SymbolicExpression
from symrl_learning.sngp.search import Search
from symrl_plants.specs import spec_of


def sngp_params(s: SearchSettings, names, value_iteration: bool) -> dict:
    """SNGPRegressor (and Search) parameters of a search section: the process model climbs twice per
    epoch (the authors' scheme), value iteration once per iteration's generations."""
    generations = s.generations_per_iteration if value_iteration else s.n_epochs * s.epoch_length
    return dict(
        population_size=s.population_size,
        n_generations=generations,
        epoch_length=s.generations_per_iteration if value_iteration else s.epoch_length,
        n_climbs=1 if value_iteration else 2,
        max_depth=s.max_depth,
        n_features=s.n_features,
        function_set=s.functions,
        max_cancellation=s.max_cancellation,
        variable_names=list(names),
    )


def symbolic_score(policy: GreedyPolicy, initial_outputs, horizon: int, plant_model=None) -> float:
    """Mean over the starts (at rest) of the sum of rho over ``horizon`` steps on a symbolic model:
    the policy's own, or ``plant_model`` (another model of the same plant: a policy judged on newer data).

    A start on which the policy finds no finite action counts -inf, so a diverging V loses.
    """
    run = run_on_model(policy, policy.model if plant_model is None else plant_model, initial_outputs, horizon)
    r = rewards_along(policy.reward, policy.layout, run.y, run.u)
    r = np.where(np.isfinite(r) & ~run.failed, r, -np.inf)
    score = float(np.mean(np.sum(r, axis=1)))
    return score if math.isfinite(score) else -math.inf


def _rss_mb() -> float:
    """This process's resident memory now, MB (Linux; nan elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except (OSError, ValueError, IndexError):
        return float("nan")


def baseline_returns(cfg: LearnConfig, model, xi: np.ndarray) -> np.ndarray:
    """``value.start: baseline``: the discounted return of the plant's baseline controller (the hopper's
    eq. 13) on the model from every row of xi, over as many steps as leave 1 % of the weight out."""
    controller = BASELINES[spec_of(cfg.plant).baseline].on(cfg.layout)
    return controller_returns(model, cfg.layout, cfg.reward.bind(cfg.layout), controller, xi, cfg.value.gamma,
                              return_horizon(cfg.value.gamma))


def _vi_run(job, model, cfg: LearnConfig, xi, v_start=None, start_returns=None):
    """One value-iteration run: (run, [(iteration, score, V as a dict), ...], its figures).

    ``start_returns``: a baseline's returns at the rows (``baseline_returns``); the run's V_0 is then fitted
    to them afresh with its own seed (``value.start_generations``), and its iterations go on from that
    population. Each run's V_0 is a candidate of its own: fits of the same returns differ in the slope
    of V that the greedy choice reads, and so in the policy they give (README, "Beyond the heuristic").

    The figures: wall seconds, and the worker's resident memory after the first
    and after the last iteration and its peak in between (MB), which show that
    memory does not grow with the iterations.
    """
    t0 = time.perf_counter()
    r, seed = job
    lay = cfg.layout
    reward = cfg.reward.bind(lay)
    s = cfg.value
    tr = transitions(model, lay, xi, cfg.actions, reward)
    inputs = ValueInputs(lay, cfg.reward.angles)  # an angle through its period (value_inputs.py)
    params = sngp_params(s, inputs.names, True)
    names = params.pop("variable_names")
    search = Search(**params)  # not SNGPRegressor: a worker without scikit-learn (search.py)
    x = np.ascontiguousarray(inputs(tr.xi), dtype=np.float64)
    w = normalized_weights(x.shape[0], None)
    state = None

    def fit_next(_, targets, j):
        nonlocal state
        if not np.all(np.isfinite(targets)):
            raise ValueError(f"value iteration {j}: the Bellman targets are not all finite")
        # Warm: from the last iteration's population.
        state, v = search.fit(x, np.asarray(targets, dtype=np.float64), w, seed, names, state)
        # Through its dict, so V is scored exactly as the policy file will hold it.
        return ValueFunction(SymbolicExpression.from_dict(v.to_dict()), inputs)

    if start_returns is not None:
        start = replace(search, n_generations=s.start_generations)
        state, v = start.fit(x, np.asarray(start_returns, dtype=np.float64), w, seed, names, None)
        v_start = ValueFunction(SymbolicExpression.from_dict(v.to_dict()), inputs)
    out, rss = [], []
    for j, v, _ in value_iteration(tr, s.gamma, s.n_iterations, fit_next, v_start=v_start):
        policy = greedy_policy(cfg, model, v, reward)
        out.append((j, symbolic_score(policy, cfg.selection_outputs, cfg.selection_horizon), v.to_dict()))
        if j:
            rss.append(_rss_mb())
    if not rss:  # no iterations (a baseline's V_0 alone)
        rss.append(_rss_mb())
    figures = {"seconds": time.perf_counter() - t0, "rss_first_mb": rss[0], "rss_last_mb": rss[-1],
               "rss_peak_mb": max(rss)}
    return r, out, figures


def greedy_policy(cfg: LearnConfig, model, v: ValueFunction, reward) -> GreedyPolicy:
    """The greedy policy of V on ``model`` with the config's actions, discount and input delay (``reward``:
    the config's reward bound to its layout)."""
    return GreedyPolicy(cfg.layout, model, v, np.array(cfg.actions), reward, cfg.value.gamma, cfg.input_delay)


def run_value_iteration(cfg: LearnConfig, model, xi: np.ndarray, executor, seeds, v_start=None,
                        start_returns=None):
    """Every run's (iteration, score, V dict) list, by run index, and every run's figures (see _vi_run).

    ``v_start``: every run's V_0 (a ValueFunction; default 0); ``start_returns``: each run fits its own V_0 to
    these returns at the rows (``baseline_returns``)."""
    results: dict[int, list] = {}
    figures: dict[int, dict] = {}
    best = -math.inf
    bar = progress_bar("value iteration runs", len(seeds))
    shared = dict(model=model, cfg=cfg, xi=xi)
    if v_start is not None:  # only then: the shared data of a plain learn stay as they were
        shared["v_start"] = v_start
    if start_returns is not None:
        shared["start_returns"] = start_returns
    runs = executor.map_unordered(_vi_run, list(enumerate(seeds)), shared)
    with bar, contextlib.closing(runs):
        for r, out, fig in runs:
            results[r] = out
            figures[r] = fig
            best = max(best, max(o[1] for o in out))
            bar.set_postfix_str(f"best reward {best:.4g}", refresh=False)
            bar.update(1)
    return results, [figures[r] for r in sorted(figures)]


def _by_reward(table, i):
    """Sort key of row i of a selection table: the higher reward first; ties: the lower run, then iteration."""
    return -table[i][2], table[i][0], table[i][1]


def select(results: dict[int, list]):
    """The table of every V-function (run, iteration, score, V dict) and the index of the selected one."""
    table = [(r, j, score, vdict) for r in sorted(results) for (j, score, vdict) in results[r]]
    best = min(range(len(table)), key=lambda i: _by_reward(table, i))
    return table, best


def reached_on_model(cfg: LearnConfig, policy, model) -> int:
    """From how many selection starts ``policy`` reaches the reference on ``model`` by the physical check's
    criterion (its duration, tolerance and reach time)."""
    results = evaluate_on_model(cfg.plant, cfg.ts, model, policy, cfg.selection_outputs, cfg.check_duration_s,
                                cfg.check_tolerance, cfg.check_reach_within_s)
    return sum(r.reached for r in results)


def check_top(cfg: LearnConfig, model, table, k: int) -> tuple[int, list[tuple[int, int]]]:
    """``selection.check_top``: of the k V-functions with the highest reward, the one whose policy reaches the
    most selection starts on the model (``reached_on_model``), ties to the higher reward; (its index in the
    table, [(index, starts reached)] of the k, best reward first).

    The reward, a sum of squared errors over the selection horizon, hardly sees a policy that settles into a
    small limit cycle about the reference, or parks just off it; the criterion does (README, "Swing-up")."""
    reward = cfg.reward.bind(cfg.layout)
    inputs = ValueInputs(cfg.layout, cfg.reward.angles)
    order = sorted((i for i in range(len(table)) if math.isfinite(table[i][2])), key=lambda i: _by_reward(table, i))
    checked = []
    for i in order[:k]:
        v = ValueFunction(SymbolicExpression.from_dict(table[i][3]), inputs)
        checked.append((i, reached_on_model(cfg, greedy_policy(cfg, model, v, reward), model)))
    best = max(checked, key=lambda c: c[1])[0]  # max keeps the first of equals: the higher reward
    return best, checked
