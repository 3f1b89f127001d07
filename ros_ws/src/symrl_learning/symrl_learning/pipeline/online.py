"""Batchwise relearning beside a live policy (the paper's future work: learning in parallel with control). No ROS.

One relearn, after each batch of closed-loop samples:

1. data: the base bags (the offline recording the current policy came from;
   none when starting from nothing) and every batch bag so far, chosen and
   weighted by the data rule (``DATA_RULES``). The newest batch's last
   ``HOLDOUT_FRACTION`` of rows is held out: the acceptance rule judges both
   models on it, data neither was fitted on;
2. the process model refitted (the learn config's model search, as ``learn``),
   each SNGP run continuing from the last relearn's population of the same run
   (``warm_populations``; kept in ``populations.json`` beside the history, since
   each relearn is a fresh process; the first relearn starts afresh);
3. value iteration and selection on the new model (as ``learn``), warm-started
   from the current policy's V (``warm_start``);
4. the candidate written as ``policies/NNNN.json`` (atomically), and judged by
   ``accept``: finite, a better selection reward on the new model than the
   current policy gets on that model, a one-step error on the held-out rows
   no worse than the current model's, on the new model the reference reached
   from no fewer starts than the current policy reaches it from (the physical
   check's criterion, on the model), and, on the current model, a reward no
   worse than ``SECOND_OPINION_FACTOR`` times the current policy's there.

The node that runs this beside the plant is nodes/online.py; the relearn runs
in a worker process, never in the control loop's.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from symrl_learning.core.narx import NarxData
from symrl_learning.io.jsonfile import ArtifactError
from symrl_learning.io.learn_config import LearnConfig
from symrl_learning.io.policy_file import load_policy, policy_to_dict, save_policy
from symrl_learning.io.populations_file import differing_settings, load_populations, save_populations
from symrl_learning.pipeline.data import model_data, read_bag
from symrl_learning.pipeline.evaluation import evaluate_starts
from symrl_learning.pipeline.process_model import fit_process_model, model_search
from symrl_learning.pipeline.stages import LearnError
from symrl_learning.pipeline.value_search import reached_on_model, search_value, symbolic_score
from symrl_learning.sngp.model import SymbolicExpression
from symrl_plants.specs import spec_of

# all: every sample alike; recent: batch samples weighted up (``recent_weight``) against
# the base recording; window: only the last ``window_batches`` batches, no base.
DATA_RULES = ("all", "recent", "window")
HOLDOUT_FRACTION = 1 / 3
SECOND_OPINION_FACTOR = 10.0  # accept: how much worse than the current policy a candidate may score on the current model
POPULATIONS = "populations.json"  # in the online learner's output folder, beside online.jsonl


@dataclass(frozen=True)
class OnlineSettings:
    data_rule: str = "recent"
    # 20: one batch of 101 samples weighs about as much as the arm's 1900-sample base recording. At 4 the base
    # held the model near the nominal arm and, on an arm with 20 % less mass, no candidate reached more than 1 of
    # 16 starts within 606 samples; at 20, 16/16 at 101-202 samples on both the lighter and the heavier arm
    # (docs/design/online-learning.md).
    recent_weight: float = 20.0
    window_batches: int = 3
    warm_start: bool = True  # value iteration starts from the current policy's V (else from 0)
    warm_populations: bool = True  # SNGP's model runs continue from the last relearn's populations

    def __post_init__(self):
        if self.data_rule not in DATA_RULES:
            raise ValueError(f"data_rule must be one of {DATA_RULES}, got {self.data_rule!r}")
        if not (math.isfinite(self.recent_weight) and self.recent_weight > 0):
            raise ValueError(f"recent_weight must be > 0, got {self.recent_weight}")
        if self.window_batches < 1:
            raise ValueError(f"window_batches must be >= 1, got {self.window_batches}")


def _concat(parts: list[NarxData]) -> NarxData:
    offsets = np.cumsum([0] + [int(p.episode.max()) + 1 if len(p) else 0 for p in parts[:-1]])
    return NarxData(parts[0].layout, np.concatenate([p.X for p in parts]), np.concatenate([p.Y for p in parts]),
                    np.concatenate([p.episode + o for p, o in zip(parts, offsets)]),
                    np.concatenate([p.k for p in parts]))


def one_step_rmse(model, data: NarxData) -> float:
    """Root mean square one-step error over all outputs (inf where the model gives no finite prediction)."""
    pred = np.asarray(model.predict(data.X), dtype=float).reshape(len(data), -1)
    err = float(np.sqrt(np.mean((pred - data.Y) ** 2)))
    return err if math.isfinite(err) else math.inf


def fit_data(cfg: LearnConfig, base_bags, batch_bags, settings: OnlineSettings, workdir: Path):
    """(rows to fit, their weights, the held-out rows of the newest batch, what went in)."""
    read = itertools.count()  # each bag its own recovery folder (read_bag), whichever list it is in

    def rows(bags, min_rows=1):
        eps = [e for b in bags for e in read_bag(b, cfg, workdir, next(read))[0]]
        return model_data(eps, cfg, min_rows)[0] if eps else None

    if not batch_bags:
        raise LearnError("no batch yet: nothing to relearn from")
    newest = rows(batch_bags[-1:])
    if newest is None or len(newest) < 6:
        raise LearnError(f"{batch_bags[-1]}: too few samples in the newest batch")
    n_fit = int(round(len(newest) * (1 - HOLDOUT_FRACTION)))
    held_out = newest.subset(np.arange(n_fit, len(newest)))
    older = batch_bags[:-1]
    if settings.data_rule == "window":
        older, base = older[len(older) - (settings.window_batches - 1):] if settings.window_batches > 1 else [], []
    else:
        base = list(base_bags)
    online_parts = [p for p in (rows(older) if older else None, newest.subset(np.arange(n_fit))) if p is not None]
    online = _concat(online_parts)
    base_rows = rows(base) if base else None
    w_online = settings.recent_weight if settings.data_rule == "recent" and base_rows is not None else 1.0
    parts, weights = [online], [np.full(len(online), w_online)]
    if base_rows is not None:
        parts.insert(0, base_rows)
        weights.insert(0, np.ones(len(base_rows)))
    data = _concat(parts)
    if len(data) < cfg.min_rows:
        raise LearnError(f"{len(data)} rows to fit, at least {cfg.min_rows} needed ({cfg.source})")
    info = {"base_rows": 0 if base_rows is None else len(base_rows), "online_rows": len(online),
            "held_out_rows": len(held_out), "online_weight": w_online, "data_rule": settings.data_rule}
    return data, np.concatenate(weights), held_out, info


def relearn(cfg: LearnConfig, base_bags, batch_bags, current_path, out_dir, index: int, executor,
            settings: OnlineSettings = OnlineSettings()) -> dict:
    """One relearn after batch ``index``: the candidate policy file and its figures (see ``accept``)."""
    t0 = time.monotonic()
    out_dir = Path(out_dir)
    (out_dir / "policies").mkdir(parents=True, exist_ok=True)
    work = out_dir / "work" / f"{index:04d}"
    work.mkdir(parents=True, exist_ok=True)
    current = load_policy(current_path) if current_path is not None else None
    if cfg.lag_search:  # relearning keeps the regressor of the policy that runs (a new one could not swap in)
        if current is None:
            raise LearnError(f"{cfg.source}: layout lags 'auto' need a current policy online; give ny and nu")
        cfg = replace(cfg, layout=current.layout, lag_search=None)
    data, w, held_out, info = fit_data(cfg, base_bags, batch_bags, settings, work)
    tr, va = data.split_rows(cfg.train_fraction, cfg.split_seed + index)
    train, val = data.subset(tr), data.subset(va)
    search = model_search(cfg) if settings.warm_populations and cfg.model.method == "sngp" else None
    start, model_start = previous_populations(out_dir / POPULATIONS, search, cfg) if search else (None, "afresh")
    fit = fit_process_model(cfg, train, val, executor, weights=(w[tr], w[va]), start=start,
                            keep_states=search is not None)
    model, states = fit.model, fit.states
    if states:
        save_populations(out_dir / POPULATIONS, search, states, {"online_batch": index, "config": cfg.source})
    v_start = current.value if current is not None and settings.warm_start else None
    found = search_value(cfg, model, train.xi, executor, v_start, judges=fit.judges)
    selection = found.selection
    v = SymbolicExpression.from_dict(found.selected.value)
    provenance = {"online_batch": index, "batches": [str(b) for b in batch_bags], "base_bags": [str(b) for b in base_bags],
                  "config": cfg.source, "data": info, "seed": cfg.seed}
    model.provenance = provenance
    doc = policy_to_dict(cfg.plant, cfg.ts, model, v, cfg.actions, cfg.value.gamma, cfg.reward, selection,
                         provenance, cfg.input_delay, cfg.input_limits)
    path = out_dir / "policies" / f"{index:04d}.json"
    save_policy(path, doc)
    candidate = load_policy(path)  # exactly what the policy node will load
    figures = {"batch": index, "candidate": str(path), "candidate_reward": selection["cumulative_reward"],
               "candidate_rmse_held_out": one_step_rmse(candidate.policy.model, held_out), **info,
               "model_start": model_start, "model_check_starts": len(cfg.selection.initial_outputs),
               "candidate_reached_on_new": reached_on_model(cfg, candidate.policy, model)}
    if current is not None:
        figures.update(current=str(current_path),
                       current_reached_on_new=reached_on_model(cfg, current.policy, model),
                       current_reward=symbolic_score(current.policy, cfg.selection.initial_outputs,
                                                     cfg.selection.horizon, plant_model=model),
                       current_rmse_held_out=one_step_rmse(current.policy.model, held_out),
                       # A second opinion: both policies on the current model, the one that has so far
                       # described the plant away from the newest data too.
                       candidate_reward_on_current=symbolic_score(candidate.policy, cfg.selection.initial_outputs,
                                                                  cfg.selection.horizon, current.policy.model),
                       current_reward_on_current=symbolic_score(current.policy, cfg.selection.initial_outputs,
                                                                cfg.selection.horizon, current.policy.model))
    figures["relearn_s"] = time.monotonic() - t0
    return figures


def previous_populations(path: Path, search, cfg: LearnConfig) -> tuple[dict | None, str]:
    """(the runs' states to continue, or None, and what the relearn starts from, in words).

    The file is the relearns' own: one that is missing, unreadable or made with another search starts
    the runs afresh (said in the history), never stops the online learner."""
    if not path.exists():
        return None, "afresh (no populations yet)"
    try:
        settings, outputs = load_populations(path)
    except ArtifactError as err:
        return None, f"afresh ({err})"
    other = differing_settings(settings, search)
    if other:
        return None, f"afresh ({path} was made with other {', '.join(other)})"
    n_inputs = len(cfg.layout.columns)
    for name in cfg.layout.outputs:
        states = outputs.get(name)
        if not states:
            return None, f"afresh ({path} has no populations of {name!r})"
        if any(st["population"]["layout"][0] != n_inputs for st in states):
            return None, f"afresh ({path}: populations of {name!r} are not over {n_inputs} inputs)"
    return outputs, f"continued from {path}"


def accept(figures: dict) -> tuple[bool, str]:
    """The acceptance rule: (swap?, why). No current policy: any finite candidate is taken."""
    def finite(v):  # a figure read back from JSON is null where it was not finite
        return v is not None and math.isfinite(v)

    reward, rmse = figures["candidate_reward"], figures["candidate_rmse_held_out"]
    if not (finite(reward) and finite(rmse)):
        return False, "candidate not finite (reward or one-step error)"
    if "current_reward" not in figures:
        return True, "first policy"
    cur_reward, cur_rmse = figures["current_reward"], figures["current_rmse_held_out"]
    cur_reward = cur_reward if finite(cur_reward) else -math.inf  # a current policy that fails on the new model
    cur_rmse = cur_rmse if finite(cur_rmse) else math.inf
    if not reward > cur_reward:
        return False, f"selection reward {reward:.4g} not better than the current policy's {cur_reward:.4g} on the new model"
    if rmse > cur_rmse:
        return False, f"one-step error on the held-out rows {rmse:.3g} worse than the current model's {cur_rmse:.3g}"
    # A limit cycle a little wider than the tolerance costs the selection reward almost nothing: such a
    # candidate scored -84.24 against -85.11 on the new model and reached 0 of 16 starts on the plant and on
    # its own model, where the current policy reached 16 (docs/design/online-learning.md).
    reached, cur_reached = figures.get("candidate_reached_on_new"), figures.get("current_reached_on_new")
    if reached is not None and cur_reached is not None and reached < cur_reached:
        n = figures.get("model_check_starts", "the")
        return False, (f"on the new model the candidate reaches the reference from {reached} of {n} starts, "
                       f"the current policy from {cur_reached}")
    # The second opinion: a model fitted where the closed loop has been (near the reference) can be wrong
    # everywhere else, and its policy with it; on the current model such a policy scored -2.3e8 where the
    # current one scored -46 (docs/benchmarks/online.md, the data rule window). Lenient: the current model may
    # itself be off the plant, and the good candidates measured scored at most 1.41x worse there.
    second, own = figures.get("candidate_reward_on_current"), figures.get("current_reward_on_current")
    if "candidate_reward_on_current" in figures and finite(own):  # null: the candidate fails there
        floor = own - (SECOND_OPINION_FACTOR - 1) * abs(own)
        if not (finite(second) and second >= floor):
            score = f"{second:.4g}" if finite(second) else "no finite reward"
            return False, (f"on the current model the candidate scores {score}, beyond "
                           f"{SECOND_OPINION_FACTOR:g}x the current policy's {own:.4g} there")
    starts = "" if reached is None or cur_reached is None else f", starts reached {reached} >= {cur_reached}"
    return True, (f"reward {reward:.4g} > {cur_reward:.4g} on the new model, held-out error {rmse:.3g} <= {cur_rmse:.3g}"
                  f"{starts}")


def _finite(v):
    """JSON has no inf or NaN: null in their place."""
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def append_history(path, entry: dict) -> None:
    """One JSON line, flushed and fsync'd: a crash loses at most the line being written."""
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(_finite(entry), allow_nan=False) + "\n")
        f.flush()
        os.fsync(f.fileno())


def read_history(path) -> list[dict]:
    """online.jsonl's decisions, in order (append_history's lines)."""
    return [json.loads(line) for line in Path(path).read_text(encoding="utf-8").splitlines() if line.strip()]


def running_policy(history: list[dict], start) -> Path:
    """The policy the policy node runs after these decisions: the last swapped candidate, else ``start``."""
    swapped = [h["candidate"] for h in history if h["decision"] == "swapped"]
    return Path(swapped[-1] if swapped else start)


def judge_on_plant(cfg: LearnConfig, policy_path, physics: dict) -> dict | None:
    """The policy on the plant's simulation model with ``physics`` overrides, from the spec's starts (None: no model)."""
    spec = spec_of(cfg.plant)
    if spec is None or spec.model is None:
        return None
    results, _ = evaluate_starts(spec.simulator(**physics), load_policy(policy_path).policy,
                                 cfg.check.initial_states, cfg.criterion)
    return {"reached": sum(r.reached for r in results), "starts": len(results),
            "median_steady_state_error": float(np.median([r.steady_state_error for r in results]))}


def run_job(job_path) -> None:
    """A relearn described by a JSON job file (written by nodes/online.py), in this process.

    Its figures go to ``result.json`` beside the job file (atomically), or its error to ``error.txt``.
    Run as ``python -m symrl_learning.pipeline.online JOB``: a child process at lower priority.
    """
    from symrl_learning.io.jsonfile import read_json, write_json_atomic, write_text_atomic
    from symrl_learning.io.learn_config import load_config
    from symrl_learning.parallel import make_executor

    job_path = Path(job_path)
    job = read_json(job_path)
    try:
        cfg = load_config(job["config"], job.get("preset"))
        with make_executor(job.get("jobs", 1)) as executor:
            figures = relearn(cfg, job["base_bags"], job["batches"], job.get("current"), job["out"], job["index"],
                              executor, OnlineSettings(**job.get("settings", {})))
        if job.get("judge_physics") is not None:
            figures["candidate_on_plant"] = judge_on_plant(cfg, figures["candidate"], job["judge_physics"])
        write_json_atomic(job_path.with_name("result.json"), _finite(figures))
    except Exception as err:  # the node reports it and keeps the current policy
        write_text_atomic(job_path.with_name("error.txt"), f"{type(err).__name__}: {err}\n")
        raise


if __name__ == "__main__":
    import sys

    from symrl_learning.report.progress import log_to_stderr

    log_to_stderr("online")
    run_job(sys.argv[1])
