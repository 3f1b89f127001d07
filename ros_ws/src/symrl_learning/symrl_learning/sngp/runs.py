"""Many independent SNGP runs, selection on validation RMSE (the paper's protocol).

Run i gets the seed derived from (seed, i) by numpy's SeedSequence, so the
runs, and hence the selected model, are the same whatever executor computes
them and however many workers it has (parallel/executor.py).

A run's worker searches with ``Search`` (search.py) and does not import
scikit-learn (86 MB of a worker's memory here); the inputs are checked, and the
runs' ``SNGPRegressor`` objects are built, in the calling process.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field

import numpy as np

from symrl_learning.parallel import make_executor

from . import kernels
from .engine import SearchState
from .features import normalized_weights


def run_seeds(seed: int, n_runs: int) -> list[int]:
    """The per-run seeds (63-bit ints) derived from one seed."""
    children = np.random.SeedSequence(int(seed)).spawn(int(n_runs))
    return [int(c.generate_state(1, np.uint64)[0] >> 1) for c in children]


def rmse(pred, y, sample_weight=None) -> float:
    y = np.asarray(y, dtype=float).reshape(-1)
    r = np.asarray(pred, dtype=float).reshape(-1) - y
    if sample_weight is None:
        return float(math.sqrt(float(np.mean(r * r))))
    w = np.asarray(sample_weight, dtype=float)
    return math.sqrt(kernels.dot(w, r * r) / float(w.sum()))


@dataclass
class RunsResult:
    """All runs of a multi-run fit; ``best`` is the validation-best model."""

    models: list  # of SNGPRegressor
    seeds: list[int]
    train_rmse: np.ndarray
    val_rmse: np.ndarray
    seconds: np.ndarray  # wall time of each run, in its worker
    best_index: int
    wall_seconds: float = 0.0
    n_jobs: int = 1
    traces: list = field(default_factory=list)  # per run: [(seconds, val RMSE) after each epoch]
    cpu_seconds: np.ndarray | None = None  # CPU time of each run (what a run costs on a shared machine)
    states: list = field(default_factory=list)  # with keep_state: each run's state structure (fit_runs' start)

    @property
    def best(self):
        return self.models[self.best_index]

    @property
    def best_val_rmse(self) -> float:
        return float(self.val_rmse[self.best_index])

    @property
    def median_val_rmse(self) -> float:
        return float(np.median(self.val_rmse))

    @property
    def run_rmses(self) -> list[float]:
        return [float(v) for v in self.val_rmse]


def select_best(val_rmse) -> int:
    """Index of the lowest validation RMSE; non-finite counts as worst, ties go to the first."""
    v = np.asarray(val_rmse, dtype=float)
    v = np.where(np.isfinite(v), v, np.inf)
    return int(np.argmin(v))


@dataclass(frozen=True)
class OneRun:
    """What one run's worker sends back."""

    index: int
    model: object  # the run's SymbolicExpression
    val_rmse: float
    seconds: float  # wall
    trace: list  # (seconds so far, validation RMSE) after every epoch, if traced
    cpu_seconds: float
    progress: tuple[int, int]  # (generations, epochs) done
    structure: list | None  # the final state's structure (``keep_state``), else None


def _one_run(job, search, names, X_train, y_train, X_val, y_val, w_train, w_val, keep_state, trace) -> OneRun:
    """One run. ``job``: (index, seed) or (index, seed, structure of a state to continue)."""
    index, seed, start = (*job, None)[:3]
    t0, c0 = time.perf_counter(), time.process_time()
    state = SearchState.from_structure(start, X_train) if start is not None else None
    steps: list = []

    def follow(state):
        # (seconds so far, validation RMSE of the model this state stands for)
        now = search.model_of(state, X_train, y_train, w_train, names)
        steps.append((time.perf_counter() - t0, rmse(now.predict(X_val), y_val, w_val)))

    state, model = search.fit(X_train, y_train, w_train, seed, names, state, callback=follow if trace else None)
    val = rmse(model.predict(X_val), y_val, w_val)
    return OneRun(index, model, val, time.perf_counter() - t0, steps, time.process_time() - c0,
                  (state.generations_done, state.epochs_done), state.structure() if keep_state else None)


def fit_runs(X_train, y_train, X_val, y_val, n_runs=30, seed=0, n_jobs=1, executor=None, progress=None,
             sample_weight=None, val_sample_weight=None, keep_state=False, trace=False, start=None,
             **params) -> RunsResult:
    """n_runs independent fits with derived seeds; all kept, best on validation RMSE.

    params are SNGPRegressor parameters (random_state is set per run).
    executor: where the runs are computed (parallel/executor.py); default: the
    local executor with n_jobs workers (-1: all CPUs). Results do not depend on either.
    progress: None or a callable taking a dict with done, total, best_val_rmse,
    elapsed_s, eta_s after each finished run.
    keep_state: keep each run's search state, as its structure (``states``: plain lists, no data; what
    ``start`` takes), so that a later fit, in any process, continues the same runs.
    start: None, or one structure per run (None: that run starts afresh): each run continues from
    its population, on these rows (the warm start of a relearn).
    trace: record (seconds, validation RMSE) after every epoch of every run, in ``traces``.
    """
    if n_runs < 1:
        raise ValueError("n_runs must be >= 1")
    # The checks of the estimator, here once: the workers get float64 C-order arrays and weights summing to 1.
    from sklearn.utils.validation import check_array, check_X_y

    from .regressor import SNGPRegressor

    params = dict(params)
    params.pop("random_state", None)
    bad = sorted(set(params) - set(SNGPRegressor().get_params()))
    if bad:  # fail before any run starts
        raise ValueError(f"invalid SNGPRegressor parameter(s) {bad}")
    template = SNGPRegressor(**params)
    search = template.search()
    search.epoch_plan()
    X_train, y_train = check_X_y(X_train, y_train, y_numeric=True, dtype=np.float64, order="C",
                                 ensure_min_samples=2)
    X_val = check_array(X_val, dtype=np.float64, order="C")
    y_val = np.asarray(y_val, dtype=float).reshape(-1)
    w_train = normalized_weights(X_train.shape[0], sample_weight)
    names = template.variable_names_for(X_train.shape[1])
    seeds = run_seeds(seed, n_runs)
    if start is not None and len(start) != n_runs:
        raise ValueError(f"start: {len(start)} states for {n_runs} runs")
    jobs = [(i, s) if start is None or start[i] is None else (i, s, start[i]) for i, s in enumerate(seeds)]
    own = executor is None
    if own:
        executor = make_executor(-1 if n_jobs is not None and n_jobs < 0 else max(1, int(n_jobs or 1)))
    shared = dict(search=search, names=names, X_train=X_train, y_train=y_train,
                  X_val=X_val, y_val=y_val, w_train=w_train, w_val=val_sample_weight,
                  keep_state=keep_state, trace=trace)
    results: list = [None] * n_runs
    t0 = time.perf_counter()
    best = math.inf
    runs = executor.map_unordered(_one_run, jobs, shared)
    with contextlib.ExitStack() as stack:
        if own:
            stack.enter_context(executor)
        stack.enter_context(contextlib.closing(runs))  # an error or Ctrl-C here stops the workers too
        for done, res in enumerate(runs, 1):
            results[res.index] = res
            best = min(best, res.val_rmse) if math.isfinite(res.val_rmse) else best
            if progress is not None:
                elapsed = time.perf_counter() - t0
                progress({"done": done, "total": n_runs, "best_val_rmse": best, "elapsed_s": elapsed,
                          "eta_s": elapsed / done * (n_runs - done)})
    models = [SNGPRegressor(**params, random_state=seed_i).adopt(r.model, seed_i, X_train, y_train, w_train,
                                                                 r.progress)
              for r, seed_i in zip(results, seeds)]
    train = np.array([m.train_rmse_ for m in models], dtype=float)
    val = np.array([r.val_rmse for r in results], dtype=float)
    secs = np.array([r.seconds for r in results], dtype=float)
    return RunsResult(models, seeds, train, val, secs, select_best(val),
                      wall_seconds=time.perf_counter() - t0, n_jobs=min(executor.n_workers, n_runs),
                      traces=[r.trace for r in results] if trace else [],
                      cpu_seconds=np.array([r.cpu_seconds for r in results], dtype=float),
                      states=[r.structure for r in results] if keep_state else [])
