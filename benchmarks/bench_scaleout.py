#!/usr/bin/env python3
"""Scale-out of learning (issue: Dask): the same artifacts from one core or a cluster, and what it costs.

  source scripts/env.sh
  python benchmarks/bench_scaleout.py --out /tmp/scaleout            # records three arm bags first
  python benchmarks/bench_scaleout.py --out DIR --bag B0 --bag B1 --bag B2 [--preset demo] [--skip-paper]
  python benchmarks/bench_scaleout.py --preset tiny [--bag B0]       # a smoke run: learn_arm.yaml's tiny, one
                                                                     # round at 1 worker, steps 1b, 3 and 4 left out

1. the arm at the ``demo`` preset on one bag with the embedded engine at 1 and
   2 jobs and with Dask (a LocalCluster started by learn, ``--scheduler
   local:N``) at 1 and 2 workers, in ``--repeat`` interleaved rounds: median wall time, Dask's overhead at the same
   worker count (target <= 5 %), the speed-up of 2 workers over 1 (target
   >= 1.8x), and whether the four runs wrote the same bytes;
   1b. ``--pairs`` times, embedded 1 and Dask 1 at the same time (one core each): Dask's overhead at
   1 worker, wall and CPU, with the machine's drift the same for both;
2. memory: every process of a run sampled every 0.2 s (peak RSS per worker
   process), and each value-iteration run's own RSS after its first and its
   last iteration (flat in the iterations: target peak <= 300 MB at the paper
   preset, measured in step 3);
3. growth with the data: the same preset on the three bags together (3x the
   rows) against one bag, time and memory (target: at most linear);
4. a projection, by calculation, of the paper preset on 30 workers from the
   measured times of paper-preset tasks (2 model runs and 2 value-iteration
   runs of the paper's size): one wave of 30 model runs, one wave of 30
   value-iteration runs, plus the serial rest measured at one job.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import common

from symrl_common.processes import executable

ARTIFACTS = ("model.json", "policy.json", "value_functions.jsonl")


def sample_trees(procs, period_s=0.2) -> list[tuple[dict[int, float], dict[int, float], float]]:
    """For each process in ``procs``, until all have exited: the peak RSS (MB) and the CPU seconds (user +
    system, as last seen before the process exited: its last period, 0.2 s at most, is missed) of every
    process under it (itself included), by pid, and when it exited (time.monotonic(), to a period)."""
    import psutil

    trees = [({}, {}) for _ in procs]  # (peak RSS by pid, CPU seconds by pid)
    ended: list[float | None] = [None for _ in procs]
    roots = [psutil.Process(proc.pid) for proc in procs]
    while None in ended:
        for i, (proc, root, (peaks, cpu)) in enumerate(zip(procs, roots, trees)):
            if ended[i] is not None:
                continue
            if proc.poll() is not None:
                ended[i] = time.monotonic()
                continue
            try:
                tree = [root] + root.children(recursive=True)
            except psutil.NoSuchProcess:
                continue
            for p in tree:
                try:
                    with p.oneshot():
                        peaks[p.pid] = max(peaks.get(p.pid, 0.0), p.memory_info().rss / 1e6)
                        t = p.cpu_times()
                        cpu[p.pid] = t.user + t.system
                except psutil.NoSuchProcess:
                    pass
        time.sleep(period_s)
    return [(peaks, cpu, end) for (peaks, cpu), end in zip(trees, ended)]


def cpu_ticks() -> tuple[int, int]:
    """(all, stolen) CPU ticks of this machine since boot (/proc/stat): steal is time the hypervisor gave
    this virtual machine's CPUs to someone else, the slow spells that no process here shows."""
    with open("/proc/stat") as f:
        ticks = [int(v) for v in f.readline().split()[1:]]
    return sum(ticks[:8]), ticks[7]


def run_learn(bags, cfg, preset, out, engine) -> dict:
    return run_learns([(bags, cfg, preset, out, engine)])[0]


def run_learns(specs) -> list[dict]:
    """``learn`` once per (bags, cfg, preset, out, engine) in ``specs``, all at the same time; each one's
    wall time, peak RSS per process, CPU seconds of its process tree, and summary."""
    cmds = [[executable("symrl_learning", "learn"), *map(str, bags), "--config", str(cfg), "--preset", preset,
             "--out", str(out), *engine] for bags, cfg, preset, out, engine in specs]
    t0, ticks0 = time.monotonic(), cpu_ticks()
    logs = [open(f"{spec[3]}.log", "w") for spec in specs]
    try:
        procs = [subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT) for cmd, log in zip(cmds, logs)]
        trees = sample_trees(procs)
    finally:
        for log in logs:
            log.close()
    total, stolen = (b - a for a, b in zip(ticks0, cpu_ticks()))
    results = []
    for cmd, spec, proc, (peaks, cpu, ended) in zip(cmds, specs, procs, trees):
        out = spec[3]
        if proc.returncode != 0:
            sys.exit(f"bench_scaleout: {' '.join(cmd)} failed; see {out}.log")
        summary = json.loads((Path(out) / "report" / "summary.json").read_text())
        workers = {pid: mb for pid, mb in peaks.items() if pid != proc.pid}
        results.append({"wall_s": ended - t0, "steal": stolen / max(total, 1),
                        "learn_s": summary["wall_time_s"], "cpu_s": sum(cpu.values()),
                        "learn_cpu_s": cpu.get(proc.pid, 0.0), "peaks": peaks,
                        "learn_peak_mb": peaks.get(proc.pid),
                        "worker_peak_mb": max(workers.values()) if workers else None, "summary": summary,
                        "out": str(out)})
    return results


def same_bytes(a, b) -> bool:
    return all((Path(a) / n).read_bytes() == (Path(b) / n).read_bytes() for n in ARTIFACTS)


def vi_memory(summary) -> str:
    figs = summary["runs"]["value_iteration_runs"]
    first = max(f["rss_first_mb"] for f in figs)
    last = max(f["rss_last_mb"] for f in figs)
    peak = max(f["rss_peak_mb"] for f in figs)
    return f"VI worker RSS after iteration 1 {first:.0f} MB, after the last {last:.0f} MB, peak {peak:.0f} MB"


def task_seconds(summary) -> tuple[list[float], list[float]]:
    """Each model run's and each value-iteration run's own seconds, timed inside its worker."""
    runs = summary["runs"]
    return [t for ts in runs["model_run_s"].values() for t in ts], [f["seconds"] for f in runs["value_iteration_runs"]]


def interleaved_rounds(bag, cfg, preset, out, repeat, counts=(1, 2)) -> dict[str, dict]:
    """Step 1: the four engines, one after another, ``repeat`` rounds; the first round's runs by name."""
    # Rounds interleave the engines so that a slow spell of the shared machine falls on all of them. The
    # machine's speed drifts by up to 40 % within minutes (an embedded learn took 107.6 s, and 148-153 s ten
    # minutes later; with 0 % steal), so the runs compared with each other run one right after the other, and
    # the order goes forward and back (e1 d1 e2 d2, then d2 e2 d1 e1): over an even number of rounds a steady drift
    # falls on both engines alike. The figures are medians over rounds.
    engines = tuple(engine for n in counts for engine in ((f"embedded {n}", ["--jobs", str(n)]),
                                                          (f"dask {n}", ["--scheduler", f"local:{n}"])))
    rounds: dict[str, list] = {name: [] for name, _ in engines}
    for k in range(repeat):
        for name, engine in (engines if k % 2 == 0 else engines[::-1]):
            r = run_learn([bag], cfg, preset, out / f"{name.replace(' ', '_')}_r{k}", engine)
            rounds[name].append(r)
            t_model, t_vi = (statistics.median(ts) for ts in task_seconds(r["summary"]))
            print(f"round {k + 1} {name:11s}: {r['wall_s']:6.1f} s wall (learn {r['learn_s']:.1f} s); peak RSS learn "
                  f"{r['learn_peak_mb']:.0f} MB, worst worker process {r['worker_peak_mb'] or 0:.0f} MB; "
                  f"{vi_memory(r['summary'])}; median task {t_model:.1f} s (model run), {t_vi:.1f} s "
                  f"(value iteration); CPU time stolen by the host {100 * r['steal']:.0f} %", flush=True)
    wall = {name: statistics.median(r["wall_s"] for r in rs) for name, rs in rounds.items()}
    runs = {name: rs[0] for name, rs in rounds.items()}
    ref = runs["embedded 1"]["out"]
    every = [r for rs in rounds.values() for r in rs]
    print(f"same bytes ({', '.join(ARTIFACTS)}) in all {len(every)} runs: "
          f"{all(same_bytes(ref, r['out']) for r in every)}")
    print("median wall over " + f"{repeat} round(s): " + ", ".join(f"{n} {w:.1f} s" for n, w in wall.items()))
    for n in counts:
        e, d = wall[f"embedded {n}"], wall[f"dask {n}"]
        pairs = [100 * (dr["wall_s"] / er["wall_s"] - 1)
                 for er, dr in zip(rounds[f"embedded {n}"], rounds[f"dask {n}"])]
        print(f"Dask overhead at {n} worker(s): {100 * (d / e - 1):+.1f} % (target <= 5 %); round by round: "
              + ", ".join(f"{p:+.1f} %" for p in pairs))
    # This machine's speed drifts by up to 2x over minutes (measured 2026-12-17: the same value-iteration run
    # 13 s and 25 s in one learn): the tasks' own times, pooled over all rounds, show whether a slower wall
    # time is the engine's cost inside the tasks or a slow spell.
    for n in counts:
        for k, what in ((0, "model runs"), (1, "value-iteration runs")):
            e, d = (statistics.median(t for r in rounds[f"{eng} {n}"] for t in task_seconds(r["summary"])[k])
                    for eng in ("embedded", "dask"))
            print(f"median {what} at {n} worker(s): embedded {e:.1f} s, Dask {d:.1f} s ({100 * (d / e - 1):+.1f} %)")
    for eng in ("embedded", "dask") if set(counts) >= {1, 2} else ():
        sp = wall[f"{eng} 1"] / wall[f"{eng} 2"]
        print(f"{eng}: 2 workers {sp:.2f}x faster than 1 (target >= 1.8x)")
    return runs


def side_by_side(bag, cfg, preset, out, pairs) -> None:
    """Step 1b: the 1-worker engines at the same time, one core each, so that the machine's drift falls on
    both alike (run after run it moved walls by 40 %, more than the 5 % asked). Dask's scheduler and nanny
    then share the cores with both runs, not with Dask's alone, so the CPU seconds of each engine's whole
    process tree are compared beside the wall times."""
    walls, cpus = [], []
    for k in range(pairs):
        e, d = run_learns([([bag], cfg, preset, out / f"pair_embedded_1_r{k}", ["--jobs", "1"]),
                           ([bag], cfg, preset, out / f"pair_dask_1_r{k}", ["--scheduler", "local:1"])])
        walls.append(d["wall_s"] / e["wall_s"] - 1)
        cpus.append(d["cpu_s"] / e["cpu_s"] - 1)
        same = same_bytes(e["out"], d["out"])
        print(f"pair {k + 1} (at the same time): embedded 1 {e['wall_s']:.1f} s wall, {e['cpu_s']:.1f} s CPU; "
              f"Dask 1 {d['wall_s']:.1f} s wall, {d['cpu_s']:.1f} s CPU (learn's own process "
              f"{d['learn_cpu_s']:.1f} s, its nanny and worker {d['cpu_s'] - d['learn_cpu_s']:.1f} s); "
              f"Dask {100 * walls[-1]:+.1f} % wall, "
              f"{100 * cpus[-1]:+.1f} % CPU; same bytes {same}; CPU time stolen by the host {100 * e['steal']:.0f} %",
              flush=True)
    print(f"Dask overhead at 1 worker, the engines at the same time (median of {pairs} pair(s)): "
          f"{100 * statistics.median(walls):+.1f} % wall, {100 * statistics.median(cpus):+.1f} % CPU of the process "
          "tree (target <= 5 %)", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", help="where the runs write (required but with --preset tiny: a temporary folder)")
    ap.add_argument("--bag", action="append", default=[], help="arm bags (three; default: record them)")
    common.add_preset(ap, "demo", learn=True)
    ap.add_argument("--skip-paper", action="store_true", help="leave out step 4 (about 6 minutes)")
    ap.add_argument("--skip-growth", action="store_true", help="leave out step 3 (about 4 minutes)")
    ap.add_argument("--repeat", type=int, help="rounds of the four runs of step 1 (medians; even: "
                    "forward and back; default 2, --preset tiny: 1)")
    ap.add_argument("--pairs", type=int, help="pairs of step 1b (embedded 1 and Dask 1 at the same time; default 2, "
                    "--preset tiny: 0)")
    args = common.sized(ap.parse_args(), {"repeat": 2, "pairs": 2}, {"repeat": 1, "pairs": 0})
    tiny = args.preset == common.TINY
    if tiny:
        args.skip_growth = args.skip_paper = True
    if args.out is None:
        if not tiny:
            ap.error("--out is required")
        args.out = str(common.temp_out("bench_scaleout_"))
    if args.repeat < 1 and not (args.skip_growth and args.skip_paper):
        ap.error("steps 3 and 4 compare with step 1's runs: with --repeat 0, give --skip-growth and --skip-paper")
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    common.print_machine()
    share = common.config_dir()
    cfg = share / "learn_arm.yaml"
    bags = [Path(b) for b in args.bag]
    if not bags:
        from symrl_learning.pipeline.collect import collect

        bags = [collect(out / f"rec{s}", "arm", share / "protocol_arm.yaml", "arm_paper", s)
                for s in range(1 if args.skip_growth else 3)]
    print(f"bags: {[str(b) for b in bags]}; preset {args.preset}; {os.cpu_count()} cores", flush=True)

    counts = (1,) if tiny else (1, 2)
    runs = interleaved_rounds(bags[0], cfg, args.preset, out, args.repeat, counts) if args.repeat > 0 else {}

    if args.pairs > 0:
        side_by_side(bags[0], cfg, args.preset, out, args.pairs)

    if not args.skip_growth:
        three = run_learn(bags, cfg, args.preset, out / "embedded_2_3x", ["--jobs", "2"])
        one = runs["embedded 2"]
        rows1, rows3 = one["summary"]["data"]["rows"], three["summary"]["data"]["rows"]
        print(f"3x the rows ({rows1} -> {rows3}, x{rows3 / rows1:.2f}): time x{three['wall_s'] / one['wall_s']:.2f}, "
              f"worst worker RSS {one['worker_peak_mb']:.0f} -> {three['worker_peak_mb']:.0f} MB "
              f"(x{three['worker_peak_mb'] / one['worker_peak_mb']:.2f}); {vi_memory(three['summary'])} "
              "(target: at most linear in rows)")

    if not args.skip_paper:
        # Paper-size tasks: 2 model runs and 2 value-iteration runs at the paper's settings.
        probe_cfg = common.with_preset(cfg, "probe", {"model": {"n_runs": 2}, "value": {"n_runs": 2}})
        paper = run_learn(bags[:1], probe_cfg, "probe", out / "paper_tasks", ["--jobs", "2"])
        # The same tasks on Dask's workers: a worker process there holds Dask too (the memory target is per worker).
        paper_dask = run_learn(bags[:1], probe_cfg, "probe", out / "paper_tasks_dask", ["--scheduler", "local:2"])
        for name, r in (("embedded", paper), ("Dask", paper_dask)):
            print(f"paper-size tasks, {name} workers: worst worker process {r['worker_peak_mb']:.0f} MB (sampled); "
                  f"{vi_memory(r['summary'])} (target peak <= 300 MB)")
        s = paper["summary"]["runs"]
        t_model = max(t for ts in s["model_run_s"].values() for t in ts)
        t_vi = max(f["seconds"] for f in s["value_iteration_runs"])
        serial = runs["embedded 1"]["summary"]["runs"]
        rest = runs["embedded 1"]["learn_s"] - sum(sum(ts) for ts in serial["model_run_s"].values()) \
            - sum(f["seconds"] for f in serial["value_iteration_runs"])
        print(f"paper-size tasks (measured, 2 of each on 2 embedded workers): model run <= {t_model:.1f} s, "
              f"value-iteration run (200 iterations, scored) <= {t_vi:.1f} s")
        projected = t_model + t_vi + rest
        print(f"PROJECTION (by calculation, not measured): the arm paper pipeline on 30 workers = one wave of 30 "
              f"model runs ({t_model:.0f} s) + one wave of 30 value-iteration runs ({t_vi:.0f} s) + the serial "
              f"rest ({rest:.0f} s, measured at one job) = {projected:.0f} s (goal < 60 s)")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
