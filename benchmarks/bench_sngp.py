#!/usr/bin/env python3
"""Table I of the paper, reproduced: SNGP process models of the arm and the hopper.

Regenerates the paper's data sets from the plant dynamics (symrl_plants):
  arm     1900 rows: 600 under a random input every step, 600 under a random input
          held 20 steps, 14 free runs (u = 0) of 50 rows from alpha0 = i*pi/8
          (i = 1..15, i != 8); xi = [alpha_k, alpha_{k-1}, u_{k-1}], input u_k,
          target alpha_{k+1}; F = {* + - sin cos sign}.
  hopper  3 x 5000 rows (random input every step, random input held 100 steps,
          heuristic (13)), a random 3000 of them; xi = [y1_k, y1_{k-1}, y2_k, y2_{k-1}],
          input u_k, targets y1_{k+1} and y2_{k+1}; F = {* + - square cube bent_identity}.
Both split 2:1 at random into training and validation rows. Regressors start
from real past samples only (no padded first lag).

Prints best and median validation RMSE over the runs beside the paper's, the
time per run and the core-minutes of the whole protocol beside the paper's 10
min per run; with --peers also pyoperon, pysindy (a library of the same
functions) and plain least squares on the same rows, with each peer's RMSE,
time, and the ratio of SNGP's time-to-that-RMSE to the peer's time.

  python benchmarks/bench_sngp.py                       # paper settings: 30 runs x 30000 generations
  python benchmarks/bench_sngp.py --runs 4 --generations 3000 --jobs 2 --peers
  python benchmarks/bench_sngp.py --problems arm --runs 10 --generations 90000 --jobs 2 --peers --peer-runs 5
                                                        # time to Operon's 60 s median: runs long enough to get there
  python benchmarks/bench_sngp.py --nguyen [--seeds 3] [--jobs 2]
  python benchmarks/bench_sngp.py --preset tiny [--nguyen]   # a smoke run: the arm, 2 runs x 200 generations
                                                             # (--nguyen: N1 and N8, one seed)

--nguyen: exact forms instead. The twelve Nguyen problems as published (Uy et al. 2011,
"Semantically-based crossover in genetic programming", Genetic Programming and Evolvable
Machines 12(2); ranges as tabulated by McDermott et al. 2012, "Genetic programming needs better
benchmarks", GECCO): 20 training points, U[-1, 1] (N7 U[0, 2], N8 U[0, 4], N9-N12 U[0, 1]^2).
Each is fitted by a default SNGPRegressor with F = {+ - * sin cos exp log sqrt} (log and sqrt
protected: of |a|), one seed per fit, and judged on 1000 fresh points of the same range: recovered
when the RMSE there is at most 1e-10 of the target's standard deviation. Prints each fit's
relative RMSE and CPU seconds (one core each) beside the target: at least 10 of 12 recovered in
every seed, in at most 20 s a fit.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import common
import numpy as np

from symrl_learning.core.narx import Episode, NarxLayout, build_dataset
from symrl_learning.report.paper import PAPER as PAPER_FIGURES
from symrl_learning.report.progress import progress_bar
from symrl_learning.sngp import ARM_SET, HOPPER_SET, fit_runs, rmse
from symrl_plants.heuristics import hopper_heuristic
from symrl_plants.specs import make_plant, spec_of

# best / median validation RMSE of Table I's experiments (section III), per problem
PAPER = {"arm": PAPER_FIGURES["arm"]["model_rmse"]["alpha"], "hopper_y1": PAPER_FIGURES["hopper"]["model_rmse"]["y1"],
         "hopper_y2": PAPER_FIGURES["hopper"]["model_rmse"]["y2"]}
PAPER_MIN_PER_RUN = 10.0


# ----------------------------------------------------------------- data


def narx_rows(outputs: np.ndarray, inputs: np.ndarray, ny: int, nu: int):
    """Rows [xi_k, u_k] -> y_{k+1} of one episode (core.narx: real past samples only).

    outputs: (N+1, n_out) samples y_0..y_N; inputs: (N,) u_0..u_{N-1}.
    """
    layout = NarxLayout(tuple(f"y{i}" for i in range(outputs.shape[1])), ny, nu)
    data = build_dataset([Episode(np.asarray(outputs, dtype=float), np.asarray(inputs, dtype=float), "bench", 0)],
                         layout)
    return data.X, data.Y


def arm_data(rng):
    plant = make_plant("arm")
    levels = np.asarray(spec_of("arm").actions)

    def episode(x0, u):
        states = plant.simulate(x0, u)
        return narx_rows(states[:, [0]], np.asarray(u, dtype=float), ny=2, nu=2)

    parts = [episode([0.0, 0.0], rng.choice(levels, size=601)),
             episode([0.0, 0.0], np.repeat(rng.choice(levels, size=31), 20)[:601])]
    parts += [episode([i * math.pi / 8, 0.0], np.zeros(51)) for i in range(1, 16) if i != 8]
    X = np.vstack([p[0] for p in parts])
    Y = np.vstack([p[1] for p in parts])
    assert X.shape == (1900, 4), X.shape
    return X, Y[:, 0]


def hopper_data(rng, n_rows=3000):
    plant = make_plant("hopper")
    levels = np.asarray(spec_of("hopper").actions)
    x0 = np.array(plant.default_state)
    N = 5001  # 5000 rows per part once the first sample (no y_{k-1}) is dropped

    def run_open(u):
        states = plant.simulate(x0, u)
        return states[:, [0, 2]], np.asarray(u, dtype=float)

    def run_heuristic():
        x, ys, us = x0.copy(), [plant.output(x0)], []
        for k in range(N):
            y1 = ys[-1][0]
            u = hopper_heuristic(y1, ys[-2][0]) if k > 0 else 0.0
            x = plant.step(x, u)
            ys.append(plant.output(x))
            us.append(u)
        return np.array(ys), np.array(us)

    parts = [run_open(rng.choice(levels, size=N)),
             run_open(np.repeat(rng.choice(levels, size=N // 100 + 1), 100)[:N]),
             run_heuristic()]
    rows = [narx_rows(y, u, ny=2, nu=1) for y, u in parts]
    X = np.vstack([r[0] for r in rows])
    Y = np.vstack([r[1] for r in rows])
    # u_{k-1} of each row, not a regressor of the paper: kept aside for the floor analysis.
    u_prev = np.concatenate([u[:-1] for _, u in parts])
    assert X.shape == (15000, 5) and u_prev.shape == (15000,), (X.shape, u_prev.shape)
    pick = np.sort(rng.choice(len(X), size=n_rows, replace=False))
    return np.column_stack([X, u_prev])[pick], Y[pick]


def split(X, Y, rng):
    perm = rng.permutation(len(X))
    n_train = math.ceil(2 * len(X) / 3)
    return X[perm[:n_train]], Y[perm[:n_train]], X[perm[n_train:]], Y[perm[n_train:]]


def problems(seed: int):
    rng = np.random.default_rng(seed)
    Xa, ya = arm_data(rng)
    arm = split(Xa, ya, rng)
    Xh, Yh = hopper_data(rng)
    Xt, Yt, Xv, Yv = split(Xh, Yh, rng)
    hop = ["y1[k]", "y1[k-1]", "y2[k]", "y2[k-1]", "u[k]"]
    aside = {"u_prev": (Xt[:, 5], Xv[:, 5])}
    Xt, Xv = Xt[:, :5], Xv[:, :5]
    return {
        "arm": (arm, ARM_SET, ["alpha[k]", "alpha[k-1]", "u[k-1]", "u[k]"], {}),
        "hopper_y1": ((Xt, Yt[:, 0], Xv, Yv[:, 0]), HOPPER_SET, hop, aside),
        "hopper_y2": ((Xt, Yt[:, 1], Xv, Yv[:, 1]), HOPPER_SET, hop, aside),
    }


# ---------------------------------------------------------------- peers


def least_squares_peer(Xt, yt, Xv, yv, basis=None):
    from symrl_learning.learners.least_squares import solve

    t0 = time.perf_counter()
    B = (lambda X: X) if basis is None else basis  # solve() adds the constant
    intercept, coef = solve(B(Xt), yt)
    return rmse(intercept + B(Xv) @ coef, yv), time.perf_counter() - t0


def poly_basis(X, degree):
    """All monomials of the columns of X up to degree: the library of learners/basis.py without functions."""
    from symrl_learning.learners.basis import basis_matrix, library

    return basis_matrix(library(X.shape[1], degree), X)


def floors(name, Xt, yt, Xv, yv, aside):
    """Least-squares references on the same rows: what a basis, or an input, is worth."""
    out = {"least_squares_raw": least_squares_peer(Xt, yt, Xv, yv)[0]}
    if name == "arm":
        out["least_squares_physics_basis"] = least_squares_peer(Xt, yt, Xv, yv, arm_physics_basis)[0]
        return out
    out["least_squares_poly3"] = least_squares_peer(Xt, yt, Xv, yv, lambda X: poly_basis(X, 3))[0]
    ut, uv = aside["u_prev"]
    # The same rows with u_{k-1} added (not in the paper's regressor): what that input is worth.
    out["least_squares_poly2_with_u_k-1"] = least_squares_peer(
        np.column_stack([Xt, ut]), yt, np.column_stack([Xv, uv]), yv, lambda X: poly_basis(X, 2))[0]
    if name == "hopper_y2":
        def hinge(X):  # max(0, extrapolated foot height): the ground contact
            return np.column_stack([poly_basis(X, 3), np.maximum(0.0, 2 * X[:, 2] - X[:, 3])[:, None]
                                    * poly_basis(X, 1)])
        out["least_squares_poly3_plus_hinge"] = least_squares_peer(Xt, yt, Xv, yv, hinge)[0]
    return out


def arm_physics_basis(X):
    """The arm's one-step map is smooth in these (sin of the angle, sign of the speed)."""
    a, a1, u1, u = X.T
    return np.column_stack([a, a1, u1, u, np.sin(a), np.sin(a1), np.sign(a - a1)])


def pysindy_peer(name, Xt, yt, Xv, yv):
    import pysindy as ps

    t0 = time.perf_counter()
    if name == "arm":
        lib = ps.PolynomialLibrary(degree=2) + ps.FourierLibrary(n_frequencies=1) + ps.CustomLibrary(
            library_functions=[lambda x, z: np.sign(x - z)], function_names=[lambda x, z: f"sign({x}-{z})"])
    else:
        lib = ps.PolynomialLibrary(degree=3) + ps.CustomLibrary(
            library_functions=[lambda x: (np.sqrt(x * x + 1) - 1) / 2 + x], function_names=[lambda x: f"bent({x})"])
    lib.fit(Xt)
    Ft, Fv = np.asarray(lib.transform(Xt)), np.asarray(lib.transform(Xv))  # plain arrays, not AxesArray
    from symrl_learning.learners.sindy import THRESHOLDS, stlsq

    best = math.inf
    for threshold in THRESHOLDS:  # the threshold sweep of learners/sindy.py, on this peer's own library
        intercept, coef = stlsq(Ft, yt, threshold)
        best = min(best, rmse(intercept + Fv @ coef, yv))
    return best, time.perf_counter() - t0


def operon_peer(name, Xt, yt, Xv, yv, seconds, seed):
    from pyoperon.sklearn import SymbolicRegressor

    symbols = "add,sub,mul,sin,cos,constant,variable" if name == "arm" else "add,sub,mul,square,constant,variable"
    t0 = time.perf_counter()
    # Tuned as Operon's authors would for errors of 1e-3 and below: its default epsilon (1e-5) and r2
    # objective make fitness differences at this accuracy vanish, and selection stalls; with
    # epsilon 1e-12 and the rmse objective it keeps improving (measured: 8.6e-3 after 120 s with the
    # defaults, 5.6e-3 to 6.3e-3 after 60 s tuned, arm data, one core). Ten local-search iterations
    # per individual are its documented setting for coefficient tuning.
    reg = SymbolicRegressor(allowed_symbols=symbols, max_length=50, max_depth=7, population_size=500,
                            generations=10**9, max_evaluations=10**12, max_time=int(seconds), n_threads=1,
                            random_state=seed, optimizer_iterations=10, epsilon=1e-12, objectives=["rmse"])
    reg.fit(Xt, yt)
    return rmse(reg.predict(Xv), yv), time.perf_counter() - t0


def time_to_reach(traces, target):
    """Per run, seconds until its validation RMSE first got to target (inf if never)."""
    out = []
    for steps in traces:
        hit = [t for t, r in steps if r <= target]
        out.append(hit[0] if hit else math.inf)
    return np.array(out)


# ----------------------------------------------------------------- main


# name: (form as text, function, number of variables, (low, high) of every variable)
NGUYEN = {
    "N1": ("x^3 + x^2 + x", lambda x: x**3 + x**2 + x, 1, (-1, 1)),
    "N2": ("x^4 + x^3 + x^2 + x", lambda x: x**4 + x**3 + x**2 + x, 1, (-1, 1)),
    "N3": ("x^5 + ... + x", lambda x: x**5 + x**4 + x**3 + x**2 + x, 1, (-1, 1)),
    "N4": ("x^6 + ... + x", lambda x: x**6 + x**5 + x**4 + x**3 + x**2 + x, 1, (-1, 1)),
    "N5": ("sin(x^2) cos(x) - 1", lambda x: np.sin(x**2) * np.cos(x) - 1, 1, (-1, 1)),
    "N6": ("sin(x) + sin(x + x^2)", lambda x: np.sin(x) + np.sin(x + x**2), 1, (-1, 1)),
    "N7": ("log(x + 1) + log(x^2 + 1)", lambda x: np.log(x + 1) + np.log(x**2 + 1), 1, (0, 2)),
    "N8": ("sqrt(x)", lambda x: np.sqrt(x), 1, (0, 4)),
    "N9": ("sin(x) + sin(y^2)", lambda x, y: np.sin(x) + np.sin(y**2), 2, (0, 1)),
    "N10": ("2 sin(x) cos(y)", lambda x, y: 2 * np.sin(x) * np.cos(y), 2, (0, 1)),
    "N11": ("x^y", lambda x, y: x**y, 2, (0, 1)),
    "N12": ("x^4 - x^3 + y^2/2 - y", lambda x, y: x**4 - x**3 + y**2 / 2 - y, 2, (0, 1)),
}
NGUYEN_SET = ("+", "-", "*", "sin", "cos", "exp", "log", "sqrt")
EXACT = 1e-10  # relative RMSE on fresh points at which a form counts as recovered
NGUYEN_SECONDS = 20.0


def nguyen_fit(name: str, seed: int) -> dict:
    """One default fit of a Nguyen problem (run in a worker process: its CPU time is the fit's)."""
    from symrl_learning.sngp import SNGPRegressor

    _, f, n_vars, (lo, hi) = NGUYEN[name]
    rng = np.random.default_rng([seed, int(name[1:])])
    X, X_test = rng.uniform(lo, hi, (20, n_vars)), rng.uniform(lo, hi, (1000, n_vars))
    y, y_test = f(*X.T), f(*X_test.T)
    t0 = time.process_time()
    model = SNGPRegressor(function_set=NGUYEN_SET, random_state=seed).fit(X, y)
    seconds = time.process_time() - t0
    rel = float(np.sqrt(np.mean((model.predict(X_test) - y_test) ** 2)) / np.std(y_test))
    return {"problem": name, "seed": seed, "relative_rmse": rel, "cpu_seconds": seconds,
            "recovered": bool(rel <= EXACT), "expression": model.expression_}


def nguyen_main(args) -> dict:
    from concurrent.futures import ProcessPoolExecutor

    names = [n for n in NGUYEN if n in args.nguyen_problems.split(",")]
    jobs = [(name, seed) for seed in range(args.seeds) for name in names]
    print(f"Nguyen {', '.join(names)}, {args.seeds} seeds, F = {{{' '.join(NGUYEN_SET)}}}, default SNGPRegressor, "
          f"{args.jobs} worker(s)", flush=True)
    with ProcessPoolExecutor(max(1, args.jobs)) as pool, progress_bar("nguyen fits", len(jobs)) as bar:
        futures = [pool.submit(nguyen_fit, name, seed) for name, seed in jobs]
        fits = []
        for fut in futures:
            fits.append(fut.result())
            bar.update(1)
    print(f"\n{'problem':8s} {'form':28s} " + " ".join(f"{'seed ' + str(s):>20s}" for s in range(args.seeds)))
    for name in names:
        form, cells = NGUYEN[name][0], [f for f in fits if f["problem"] == name]
        print(f"{name:8s} {form:28s} " + " ".join(
            f"{c['relative_rmse']:9.1e} {c['cpu_seconds']:5.1f}s {'ok' if c['recovered'] else '--':>3s}" for c in cells))
    per_seed = [sum(f["recovered"] for f in fits if f["seed"] == s) for s in range(args.seeds)]
    every = [n for n in names if all(f["recovered"] for f in fits if f["problem"] == n)]
    slowest = max(f["cpu_seconds"] for f in fits)
    missed = [n for n in names if n not in every]
    target = 10 if len(names) == len(NGUYEN) else len(names)  # at least 10 of the 12; of a few named: all
    print(f"\nrecovered (relative RMSE <= {EXACT:g} on 1000 fresh points) per seed: {per_seed} of {len(names)}; "
          f"in every seed: {len(every)} of {len(names)} (target >= {target}); "
          f"missed in some seed: {', '.join(missed) or 'none'}")
    print(f"slowest fit {slowest:.1f} s of CPU (target <= {NGUYEN_SECONDS:g} s); median "
          f"{float(np.median([f['cpu_seconds'] for f in fits])):.1f} s")
    for f in fits:
        if not f["recovered"]:
            print(f"  missed {f['problem']} seed {f['seed']}: {f['expression'][:160]}")
    return {"settings": vars(args), "nguyen": fits, "recovered_per_seed": per_seed, "recovered_every_seed": every}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_preset(ap)
    ap.add_argument("--problems", help="default arm,hopper_y1,hopper_y2; --preset tiny: arm")
    ap.add_argument("--runs", type=int, help="default 30; --preset tiny: 2")
    ap.add_argument("--generations", type=int, help="generations per climb (paper and default: 30000; tiny: 200)")
    ap.add_argument("--epoch-length", type=int, help="default 1000; --preset tiny: 100")
    ap.add_argument("--climbs", type=int, default=2, help="climbs per epoch (authors: 2)")
    ap.add_argument("--population", type=int, help="default 500; --preset tiny: 100")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="any other SNGPRegressor parameter (repeatable), e.g. --param n_transformed=20")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (results do not depend on it)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the runs")
    ap.add_argument("--data-seed", type=int, default=2019)
    ap.add_argument("--peers", action="store_true", help="also run pyoperon, pysindy and least squares")
    ap.add_argument("--peer-seconds", type=float, default=60.0, help="Operon time budget per run")
    ap.add_argument("--peer-runs", type=int, default=3, help="Operon runs (seeds) per problem")
    ap.add_argument("--out", help="write all figures as JSON here")
    ap.add_argument("--nguyen", action="store_true", help="the Nguyen exact-form benchmarks instead (see above)")
    ap.add_argument("--seeds", type=int, help="--nguyen: seeds per problem (default 3; --preset tiny: 1)")
    ap.add_argument("--nguyen-problems", help="--nguyen: which, comma-separated (default all 12; tiny: N1,N8)")
    args = common.sized(ap.parse_args(argv),
                        {"problems": "arm,hopper_y1,hopper_y2", "runs": 30, "generations": 30000,
                         "epoch_length": 1000, "population": 500, "seeds": 3, "nguyen_problems": ",".join(NGUYEN)},
                        {"problems": "arm", "runs": 2, "generations": 200, "epoch_length": 100, "population": 100,
                         "seeds": 1, "nguyen_problems": "N1,N8"})
    common.print_machine()
    if args.nguyen:
        results = nguyen_main(args)
        if args.out:
            with open(args.out, "w") as f:
                json.dump(results, f, indent=1)
        return results

    t_data = time.perf_counter()
    probs = problems(args.data_seed)
    print(f"data built in {time.perf_counter() - t_data:.1f}s "
          f"(arm {len(probs['arm'][0][0])}+{len(probs['arm'][0][2])} rows, "
          f"hopper {len(probs['hopper_y1'][0][0])}+{len(probs['hopper_y1'][0][2])} rows)", flush=True)
    results = {"settings": vars(args), "problems": {}}
    for name in args.problems.split(","):
        (Xt, yt, Xv, yv), fset, names, aside = probs[name]
        params = dict(population_size=args.population, n_generations=args.generations,
                      epoch_length=args.epoch_length, n_climbs=args.climbs, function_set=fset,
                      variable_names=names)
        for item in args.param:
            key, _, value = item.partition("=")
            params[key] = json.loads(value)
        print(f"\n== {name}: {args.runs} runs, {args.generations} generations x {args.climbs} climbs, "
              f"{len(Xt)} training rows", flush=True)
        with progress_bar(f"sngp {name}", args.runs) as bar:
            def progress(p, bar=bar):
                bar.set_postfix_str(f"best val RMSE {p['best_val_rmse']:.4g}", refresh=False)
                bar.update(1)

            runs = fit_runs(Xt, yt, Xv, yv, n_runs=args.runs, seed=args.seed, n_jobs=args.jobs, progress=progress,
                            trace=args.peers, **params)
        res = {
            "best_val_rmse": runs.best_val_rmse, "median_val_rmse": runs.median_val_rmse,
            "val_rmse": runs.run_rmses, "train_rmse": [float(v) for v in runs.train_rmse],
            "seconds_per_run": [float(s) for s in runs.seconds], "wall_seconds": runs.wall_seconds,
            "cpu_seconds_per_run": [float(s) for s in runs.cpu_seconds],
            "core_minutes": float(np.sum(runs.cpu_seconds) / 60.0), "best_expression": runs.best.expression_,
            "best_complexity": runs.best.complexity_, "paper": PAPER[name],
        }
        print(f"best model ({runs.best.complexity_} nodes): {runs.best.expression_}", flush=True)
        ls_r, ls_t = least_squares_peer(Xt, yt, Xv, yv)
        res["floors"] = floors(name, Xt, yt, Xv, yv, aside)
        if args.peers:
            peers = {"least squares": (ls_r, ls_t)}
            jobs = [("pysindy", lambda: pysindy_peer(name, Xt, yt, Xv, yv))]
            jobs += [(f"operon#{r}", lambda r=r: operon_peer(name, Xt, yt, Xv, yv, args.peer_seconds, args.seed + r))
                     for r in range(args.peer_runs)]
            for peer, job in jobs:
                try:  # a broken or missing peer costs its row, not the benchmark
                    peers[peer] = job()
                except ImportError:
                    print(f"{peer}: not installed (pip install -r requirements-peers.txt)", flush=True)
                except Exception as exc:  # noqa: BLE001
                    print(f"{peer}: failed: {exc!r}", flush=True)
            res["traces"] = runs.traces
            res["peers"] = {}
            for peer, (r, t) in peers.items():
                reach = time_to_reach(runs.traces, r)
                med = float(np.median(reach))
                res["peers"][peer] = {"val_rmse": r, "seconds": t, "sngp_median_seconds_to_reach": med,
                                      "sngp_runs_reaching": int(np.sum(np.isfinite(reach))),
                                      "time_ratio": med / t if t > 0 else math.inf}
        results["problems"][name] = res
        if args.out:  # after each problem, so a late failure keeps what was measured
            with open(args.out, "w") as f:
                json.dump(results, f, indent=1)
    print_table(results)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(results, f, indent=1)
    return results


def print_table(results):
    print("\nTable I reproduced (validation RMSE; paper in parentheses)")
    print(f"{'problem':10s} {'best':>20s} {'median':>20s} {'cpu s/run':>9s} {'core-min':>9s} {'paper core-min':>15s}"
          f" {'LS raw':>9s}")
    n_runs = results["settings"]["runs"]
    for name, r in results["problems"].items():
        pb, pm = r["paper"]
        print(f"{name:10s} {r['best_val_rmse']:9.3e} ({pb:8.2e}) {r['median_val_rmse']:9.3e} ({pm:8.2e})"
              f" {np.mean(r['cpu_seconds_per_run']):9.1f} {r['core_minutes']:9.2f} {PAPER_MIN_PER_RUN * n_runs:15.0f}"
              f" {r['floors']['least_squares_raw']:9.2e}")
    print("\nLeast-squares references on the same rows (validation RMSE)")
    for name, r in results["problems"].items():
        print(f"  {name:10s} " + ", ".join(f"{k} {v:.3e}" for k, v in r["floors"].items()))
    for name, r in results["problems"].items():
        operon = [p for peer, p in r.get("peers", {}).items() if peer.startswith("operon#")]
        if operon:
            med = float(np.median([p["val_rmse"] for p in operon]))
            secs = float(np.median([p["seconds"] for p in operon]))
            reach = time_to_reach(r["traces"], med) if "traces" in r else None
            t_sngp = float(np.median(reach)) if reach is not None else math.nan
            print(f"  {name}: Operon's median RMSE over {len(operon)} seeds, {med:.3e} in {secs:.0f} s; SNGP's runs "
                  f"reach it in a median {t_sngp:.1f} s: {secs / t_sngp:.2g}x sooner (target >= 5x)")
        for peer, p in r.get("peers", {}).items():
            print(f"  peer {peer:14s} {name:10s} val RMSE {p['val_rmse']:9.3e} in {p['seconds']:7.2f}s;"
                  f" SNGP median time to that RMSE {p['sngp_median_seconds_to_reach']:7.2f}s"
                  f" ({p['sngp_runs_reaching']} runs reach it), ratio {p['time_ratio']:.3g}")


if __name__ == "__main__":
    main()
