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
import logging
import math
import os
import time
from dataclasses import dataclass, replace

import numpy as np

from symrl_learning.core.policy import GreedyPolicy
from symrl_learning.core.rollout import rewards_along
from symrl_learning.core.value_inputs import ValueFunction, ValueInputs
from symrl_learning.core.vi import controller_returns, return_horizon, transitions, value_iteration
from symrl_learning.io.learn_config import LearnConfig
from symrl_learning.pipeline.evaluation import HeuristicController, evaluate_on_model, run_on_model
from symrl_learning.pipeline.stages import LearnError, stage_seed
from symrl_learning.report.progress import progress_bar
from symrl_learning.sngp.features import normalized_weights
from symrl_learning.sngp.model import SymbolicExpression
from symrl_learning.sngp.search import Search
from symrl_plants.specs import spec_of

log = logging.getLogger(__name__)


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
    controller = HeuristicController.on(spec_of(cfg.plant).baseline, cfg.layout)
    return controller_returns(model, cfg.layout, cfg.reward.bind(cfg.layout), controller, xi, cfg.value.gamma,
                              return_horizon(cfg.value.gamma))


def _vi_run(job, model, cfg: LearnConfig, xi, v_start=None, start_returns=None):
    """One value-iteration run: (run, [(iteration, score, V as a dict), ...], its figures).

    ``start_returns``: a baseline's returns at the rows (``baseline_returns``); the run's V_0 is then fitted
    to them afresh with its own seed (``value.start_generations``), and its iterations go on from that
    population. Each run's V_0 is a candidate of its own: fits of the same returns differ in the slope
    of V that the greedy choice reads, and so in the policy they give (docs/design/value-iteration.md).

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
    params = s.sngp_params(inputs.names)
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
        out.append((j, symbolic_score(policy, cfg.selection.initial_outputs, cfg.selection.horizon), v.to_dict()))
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


@dataclass(frozen=True)
class Candidate:
    """A V-function of value iteration, with where it came from and its selection score."""

    run: int
    iteration: int
    score: float  # cumulative reward on the model (symbolic_score); -inf: diverged
    value: dict  # the V-function as its dict (SymbolicExpression.to_dict)

    @property
    def is_zero(self) -> bool:
        """The paper's V_0 = 0 (core/vi.py), which has no expression."""
        return self.value.get("kind") == "zero"

    def by_reward(self):
        """Sort key: the higher reward first; ties: the lower run, then iteration."""
        return -self.score, self.run, self.iteration


def select(results: dict[int, list]) -> tuple[list[Candidate], int]:
    """The table of every V-function and the index of the selected one."""
    table = [Candidate(r, j, score, vdict) for r in sorted(results) for (j, score, vdict) in results[r]]
    best = min(range(len(table)), key=lambda i: table[i].by_reward())
    return table, best


def reached_on_model(cfg: LearnConfig, policy, model) -> int:
    """From how many selection starts ``policy`` reaches the reference on ``model`` by the physical check's
    criterion (its duration, tolerance and reach time)."""
    results = evaluate_on_model(cfg.plant, cfg.ts, model, policy, cfg.selection.initial_outputs, cfg.criterion)
    return sum(r.reached for r in results)


def check_top(cfg: LearnConfig, model, table, k: int, judges=None) -> tuple[int, list[tuple[int, list[int]]]]:
    """``selection.check_top``: of the k V-functions with the highest reward, the one whose policy reaches the
    most selection starts (``reached_on_model``) on the worst of the models ``judges`` (default: ``model``
    alone), ties to the most over them all, then to the higher reward; (its index in the table, [(index,
    [starts reached on each judge])] of the k, best reward first).

    The policy always plans on ``model``; the judges play the plant. The reward, a sum of squared errors over
    the selection horizon, hardly sees a policy that settles into a small limit cycle about the reference,
    or parks just off it; the criterion does (docs/design/swing-up.md). One model cannot show a V that
    leans on where it is wrong, where the data are thin; the runners-up of its runs differ there."""
    reward = cfg.reward.bind(cfg.layout)
    inputs = ValueInputs(cfg.layout, cfg.reward.angles)
    judges = list(judges) if judges else [model]
    # V_0 = 0 is no candidate (search_value refuses to select it): it is not checked either.
    order = sorted((i for i in range(len(table)) if math.isfinite(table[i].score) and not table[i].is_zero),
                   key=lambda i: table[i].by_reward())
    if not order:
        raise LearnError("selection.check_top: no V-function but V_0 = 0 has a finite reward on the model")
    checked = []
    for i in order[:k]:
        policy = greedy_policy(cfg, model, ValueFunction(SymbolicExpression.from_dict(table[i].value), inputs), reward)
        checked.append((i, [reached_on_model(cfg, policy, judge) for judge in judges]))
    return checked[best_checked(checked)][0], checked


def best_checked(checked) -> int:
    """Which of check_top's [(index, [starts reached on each judge])], best reward first, is selected: the most
    starts on the worst judge, then on them all, then the first (the higher reward)."""
    return max(range(len(checked)), key=lambda c: (min(checked[c][1]), sum(checked[c][1]), -c))


@dataclass(frozen=True)
class ValueSearchResult:
    """What ``search_value`` gives."""

    table: list[Candidate]  # every V-function (value_search.select)
    best: int  # the selected one's index in the table
    selection: dict  # its selection figures (policy.json's ``selection``)
    rows: np.ndarray  # the mask of the rows value iteration used
    run_figures: list[dict]  # each run's time and memory (value_search._vi_run)

    @property
    def selected(self) -> Candidate:
        return self.table[self.best]


def search_value(cfg: LearnConfig, model, xi: np.ndarray, executor, v_start=None, judges=None) -> ValueSearchResult:
    """Value iteration on the rows ``xi`` (those in value.domain), every V scored on ``model``;
    ``v_start``: V_0 of every run (default 0); ``judges``: the models ``selection.check_top`` judges on
    (``ProcessFit.judges``; default ``model`` alone)."""
    keep = cfg.rows.value_rows(cfg.layout, xi)
    if keep.sum() < cfg.min_rows:
        raise LearnError(f"{int(keep.sum())} training rows lie in value.domain {cfg.rows.value_domain}; "
                         f"at least {cfg.min_rows} needed ({cfg.source})")
    log.info(f"value iteration on {int(keep.sum())} of {len(keep)} training rows"
        + (f" (value.domain {cfg.rows.value_domain})" if cfg.rows.value_domain else ""))
    seeds = [stage_seed(cfg.seed, 100 + r) for r in range(cfg.value.n_runs)]
    start_returns = None
    if cfg.value.start == "baseline" and v_start is None:  # (a relearn's warm start keeps the live V)
        t0 = time.monotonic()
        start_returns = baseline_returns(cfg, model, xi[keep])
        log.info(f"value.start baseline: the {spec_of(cfg.plant).baseline} controller's discounted returns on the model "
            f"from {len(start_returns)} rows in {time.monotonic() - t0:.1f} s (from {start_returns.min():.4g} to "
            f"{start_returns.max():.4g}); each run fits its V_0 to them")
    results, vi_figures = run_value_iteration(cfg, model, xi[keep], executor, seeds, v_start, start_returns)
    table, best = select(results)
    if not math.isfinite(table[best].score):
        raise LearnError("every V-function diverged on the symbolic model; no policy to select")
    checked = None
    if cfg.selection.check_top:
        best, checked = check_top(cfg, model, table, cfg.selection.check_top, judges)
        on = "the model" if len(checked[0][1]) == 1 else f"each of {len(checked[0][1])} models"
        log.info(f"selection.check_top: starts reached on {on} (of {len(cfg.selection.initial_outputs)}) by the "
            f"{len(checked)} best V-functions by reward: {' '.join('/'.join(map(str, n)) for _, n in checked)}; "
            f"selected number {[i for i, _ in checked].index(best) + 1}")
    chosen = table[best]
    if chosen.is_zero:  # (a warm start's V_0 is the V it started from: a fair candidate)
        raise LearnError("the best V-function is V_0 = 0; value iteration found nothing better")
    horizon = cfg.selection.horizon
    selection = {
        "cumulative_reward": chosen.score,
        "median_reward": float(np.median([c.score for c in table])),
        "run": chosen.run,
        "iteration": chosen.iteration,
        "n_value_functions": len(table),
        "horizon_steps": horizon,
        "definition": (f"Cumulative reward: the undiscounted sum of rho over {horizon} steps of the greedy "
                       f"policy on the symbolic model, from each of {len(cfg.selection.initial_outputs)} starts at "
                       "rest, averaged over the starts."),
    }
    if start_returns is not None:
        baseline = spec_of(cfg.plant).baseline
        selection["value_start"] = {"baseline": baseline, "rows": len(start_returns),
                                    "steps": return_horizon(cfg.value.gamma),
                                    "generations": cfg.value.start_generations}
        selection["definition"] += (f" Each run's V_0 is fitted to the {baseline} controller's "
                                    "discounted returns on the model and is a candidate itself.")
    if checked is not None:
        selection["check_top"] = [{"run": table[i].run, "iteration": table[i].iteration,
                                   "cumulative_reward": table[i].score, "starts_reached_on_model": n[0],
                                   **({"starts_reached_on_models": n} if len(n) > 1 else {})}
                                  for i, n in checked]
        if len(checked[0][1]) == 1:
            selection["definition"] += (f" Of the {len(checked)} best by it, the one reaching the most starts on the "
                                        f"model ({cfg.criterion.describe()}) is selected; ties: the higher reward.")
        else:
            selection["definition"] += (
                f" Of the {len(checked)} best by it, the one whose policy (planning on the model) reaches the most "
                f"starts ({cfg.criterion.describe()}) on the worst of {len(checked[0][1])} models (the best runs' "
                "k-th models) is selected; ties: the most on them all, then the higher reward.")
    return ValueSearchResult(table, best, selection, keep, vi_figures)
