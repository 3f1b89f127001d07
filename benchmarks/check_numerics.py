#!/usr/bin/env python3
"""Same bytes on every machine: the same fit, learn run and online relearn under each BLAS kernel and
numpy SIMD setting this machine can run, compared file by file.

  python benchmarks/check_numerics.py                      the arm, preset tiny (about 1 min on 2 cores)
  python benchmarks/check_numerics.py --preset demo        the README's default preset (about 20 min)
  python benchmarks/check_numerics.py --bags BASE BATCH    your own two bags of the arm protocol
  python benchmarks/check_numerics.py --coretypes Nehalem  fewer settings (here 4): a quicker smoke run

Each setting runs in a process of its own, because OpenBLAS reads OPENBLAS_CORETYPE and numpy reads
NPY_DISABLE_CPU_FEATURES when they load. The settings: the machine's defaults; each OPENBLAS_CORETYPE
of CORETYPES that this CPU runs, one per architecture OpenBLAS reports (a probe leaves out those that
die of an illegal instruction); numpy's dispatched SIMD targets all switched off, alone and with the
first other core type. Each process fits SNGPRegressor (defaults) to 2 sin(x0) cos(x1), learns from
BASE (learn_arm.yaml at the preset, one worker) and relearns once with BATCH as online does
(pipeline/online.py). Compared: the fitted expression's model dict, model.json, policy.json,
value_functions.jsonl and the relearn's candidate policy and populations.json.
Exit 0 when every setting gave the same bytes, 1 when one did not (the differing files are named).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import common

CORETYPES = ("Haswell", "Zen", "SkylakeX", "CooperLake", "SapphireRapids", "Sandybridge", "Nehalem", "Core2",
             "Prescott")
# A product that runs OpenBLAS's level-3 kernel, then the architecture it reports: a core type the CPU
# cannot execute dies of an illegal instruction here, not in the middle of a learn run.
PROBE = ("import numpy as np; from threadpoolctl import threadpool_info; a = np.ones((64, 64)); a @ a; "
         "print([i.get('architecture') for i in threadpool_info() if i.get('user_api') == 'blas'][0])")
COMPARED = ("fit/model_dict.json", "learn/model.json", "learn/policy.json", "learn/value_functions.jsonl",
            "online/candidate_policy.json", "online/populations.json")


def settings(coretypes=CORETYPES) -> list[tuple[str, dict]]:
    """(name, environment overrides) of every setting to compare."""
    import numpy._core._multiarray_umath as umath  # numpy's own record of its dispatch targets

    dispatched = [f for f in umath.__cpu_dispatch__ if umath.__cpu_features__.get(f)]
    runnable = runnable_coretypes(coretypes)
    out = [("default", {})]
    out += [(f"OPENBLAS_CORETYPE={c}", {"OPENBLAS_CORETYPE": c}) for c in runnable]
    if dispatched:
        off = " ".join(dispatched)
        out.append((f"NPY_DISABLE_CPU_FEATURES={off}", {"NPY_DISABLE_CPU_FEATURES": off}))
        if runnable:
            out.append((f"{runnable[0]}, numpy SIMD off", {"OPENBLAS_CORETYPE": runnable[0],
                                                            "NPY_DISABLE_CPU_FEATURES": off}))
    return out


def runnable_coretypes(coretypes=CORETYPES) -> list[str]:
    """The core types of ``coretypes`` this CPU runs, one per architecture OpenBLAS reports, the default's left out."""
    seen, out = set(), []
    for c in (None, *coretypes):
        env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
        probe = subprocess.run([sys.executable, "-c", PROBE], env=env if c is None else {**env, "OPENBLAS_CORETYPE": c},
                               capture_output=True, text=True)
        arch = probe.stdout.strip().lower()
        if probe.returncode == 0 and arch not in seen:
            seen.add(arch)
            if c is None:
                continue
            out.append(c)
    return out


# ------------------------------------------------------------------ worker (one setting, one process)

def worker(base: Path, batch: Path, preset: str, seed: int, out: Path) -> dict:
    # Imported here: the parent needs none of the learning stack.
    from dataclasses import replace

    import numpy as np
    from ament_index_python.packages import get_package_share_directory
    from threadpoolctl import threadpool_info

    from symrl_learning.io.jsonfile import write_json_atomic
    from symrl_learning.io.learn_config import load_config
    from symrl_learning.parallel import InlineExecutor
    from symrl_learning.pipeline.learn import learn
    from symrl_learning.pipeline.online import relearn
    from symrl_learning.sngp import SNGPRegressor

    blas = [i for i in threadpool_info() if i.get("user_api") == "blas"]
    rng = np.random.default_rng(seed)
    X = rng.uniform(-3, 3, (300, 2))
    fit = SNGPRegressor(random_state=seed).fit(X, 2 * np.sin(X[:, 0]) * np.cos(X[:, 1]))
    (out / "fit").mkdir(parents=True)
    write_json_atomic(out / "fit" / "model_dict.json", fit.model_.to_dict())
    cfg = load_config(Path(get_package_share_directory("symrl_learning")) / "config" / "learn_arm.yaml", preset)
    cfg = replace(cfg, seed=seed)
    learn([base], cfg, out / "learn", executor=InlineExecutor())
    figures = relearn(cfg, [base], [batch], out / "learn" / "policy.json", out / "online", 1, InlineExecutor())
    Path(figures["candidate"]).replace(out / "online" / "candidate_policy.json")
    return {"blas": ", ".join(sorted({f"{i.get('internal_api')} {i.get('architecture')}" for i in blas})),
            "files": {name: hashlib.sha256((out / name).read_bytes()).hexdigest() for name in COMPARED}}


# ------------------------------------------------------------------ parent

def run_setting(name: str, env: dict, base: Path, batch: Path, preset: str, seed: int, work: Path) -> dict:
    out = work / name.replace("=", "_").replace(" ", "_").replace(",", "")
    cmd = [sys.executable, __file__, "--worker", str(out), "--bags", str(base), str(batch), "--preset", preset,
           "--seed", str(seed)]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, env={**os.environ, **env}, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"setting {name}: the worker failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    return {"setting": name, "seconds": round(time.monotonic() - t0, 1), **result}


def compare(results: list[dict]) -> list[str]:
    """The files whose bytes differ between settings."""
    return [name for name in COMPARED if len({r["files"][name] for r in results}) > 1]


def record_bags(work: Path, seed: int) -> tuple[Path, Path]:
    from ament_index_python.packages import get_package_share_directory

    from symrl_learning.pipeline.collect import collect

    share = Path(get_package_share_directory("symrl_learning")) / "config"
    print("recording two bags of the arm protocol (plant_sim lockstep, excitation, recorder) ...", flush=True)
    base = collect(work / "base", "arm", share / "protocol_arm.yaml", "arm_paper", seed)
    batch = collect(work / "batch", "arm", share / "protocol_arm.yaml", "arm_paper", seed + 1)
    return base, batch


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    common.add_preset(ap, "tiny", learn=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--bags", nargs=2, type=Path, metavar=("BASE", "BATCH"), help="two arm bags (default: recorded)")
    ap.add_argument("--coretypes", type=lambda v: tuple(v.split(",")), default=CORETYPES,
                    help=f"OpenBLAS core types to try, comma-separated (default {','.join(CORETYPES)})")
    ap.add_argument("--jobs", type=int, default=2, help="settings run side by side (default 2)")
    ap.add_argument("--work", type=Path, help="where the runs write (default: a temporary folder)")
    ap.add_argument("--json", type=Path, help="also write the results here")
    ap.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker is not None:
        print(json.dumps(worker(*args.bags, args.preset, args.seed, args.worker)))
        return 0
    common.print_machine()
    with tempfile.TemporaryDirectory(prefix="symrl-numerics-") as tmp:
        work = args.work or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        base, batch = args.bags if args.bags else record_bags(work, args.seed)
        todo = settings(args.coretypes)
        print(f"{common.machine()}; preset {args.preset}, seed {args.seed}; {len(todo)} settings, {args.jobs} at a time",
              flush=True)
        with ThreadPoolExecutor(max(1, args.jobs)) as pool:
            futures = [pool.submit(run_setting, name, env, base, batch, args.preset, args.seed, work)
                       for name, env in todo]
            results = []
            for f in futures:
                results.append(f.result())
                r = results[-1]
                print(f"  {r['setting']:<48} BLAS {r['blas']:<22} {r['seconds']:6.1f} s  "
                      f"policy {r['files']['learn/policy.json'][:12]}", flush=True)
    differ = compare(results)
    kernels = sorted({r["blas"] for r in results})
    print(f"{len(kernels)} BLAS kernels seen ({'; '.join(kernels)}), {len(results)} settings: "
          + ("the same bytes in every file compared" if not differ else f"DIFFERENT: {', '.join(differ)}"))
    if args.json:
        args.json.write_text(json.dumps({"machine": common.machine(), "preset": args.preset, "seed": args.seed,
                                         "results": results, "differ": differ}, indent=1))
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
