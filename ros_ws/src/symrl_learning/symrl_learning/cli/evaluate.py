"""evaluate: a policy file on a plant from a set of initial states.

    evaluate POLICY [--plant arm] [--engine pure|ros] [--mode lockstep|realtime]
             [--duration 10] [--tolerance 0.1] [--refine] [--out DIR]

Engines:
  pure  the policy on the plant's simulation model in this process (fast);
  ros   the real plant_sim node, the real policy node and a recorder capturing
        the run, started as processes; this process resets the plant to each
        initial state and reads the measurements back.

Both need the plant's simulation model (symrl_plants.specs); a policy for a
plant without one (the pendulum rig, a user's own plant) is refused.

It prints per initial state the time to reach and stay within the tolerance
of the reference, the steady-state error and the cumulative reward (the sum of
rho over the run), a summary beside the paper's claim, and writes PNG plots
(outputs, reference, and the input in a bottom panel) and results.json.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from symrl_learning.io.jsonfile import ArtifactError, write_json_atomic
from symrl_learning.io.policy_file import check_policy_fits, load_policy
from symrl_learning.pipeline.evaluation import evaluate_starts, judge
from symrl_learning.report.plots import plot_runs
from symrl_learning.report.summary import results_table
from symrl_plants.specs import spec_of


class EvaluateError(ValueError):
    pass


def evaluate(policy_path, plant_name=None, engine="pure", mode="lockstep", duration_s=None, tolerance=0.1,
             reach_within_s=5.0, refine=False, out=None, starts=None):
    """(results, rollout, out dir, plant name); see the module's docstring."""
    loaded = load_policy(policy_path)
    plant_name = plant_name or loaded.plant
    check_policy_fits(loaded, plant_name)
    spec = spec_of(plant_name)
    if spec is None or spec.model is None:
        raise EvaluateError(f"plant {plant_name!r} has no simulation model in symrl_plants, so there is "
                            "nothing to evaluate the policy on here; run it on the plant itself")
    plant = spec.simulator()
    starts = [list(s) for s in (starts if starts is not None else spec.starts)]
    duration_s = duration_s or 10.0
    n_steps = int(round(duration_s / plant.ts))
    out = Path(out) if out else Path(f"evaluate-{plant.name}-{engine}")
    out.mkdir(parents=True, exist_ok=True)
    bag = None
    if engine == "pure":
        results, run = evaluate_starts(plant, loaded.policy, starts, duration_s, tolerance, reach_within_s, refine)
    else:
        from symrl_learning.nodes.evaluator import run_on_ros  # rclpy only for this engine

        run, bag = run_on_ros(loaded, plant, starts, n_steps, mode, refine, out)
        results = judge(plant, loaded.policy, starts, run, tolerance, reach_within_s)
    names = list(loaded.layout.outputs)
    ref = loaded.policy.reward.spec.reference
    for i in range(0, len(run), 4):
        group = [(f"x0={np.round(starts[j][0], 2)}", run.t, run.y[j], run.u[j]) for j in range(i, min(i + 4, len(run)))]
        plot_runs(out / f"runs_{i // 4:02d}.png", group, names, ref,
                  title=f"{plant.name}, {engine} engine: policy {Path(loaded.path).name}")
    doc = {"policy": loaded.path, "sha256": loaded.sha256, "plant": plant.name, "engine": engine,
           "mode": mode if engine == "ros" else None, "duration_s": duration_s, "tolerance": tolerance,
           "refine": refine, "bag": str(bag) if bag else None, "results": [r.to_dict() for r in results],
           "trajectories": [{"y": run.y[i].tolist(), "u": run.u[i].tolist()} for i in range(len(run))]}
    write_json_atomic(out / "results.json", doc)
    return results, run, out, plant.name


def main(argv=None):
    ap = argparse.ArgumentParser(prog="evaluate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policy", help="policy.json")
    ap.add_argument("--plant", help="arm | hopper (default: the policy's)")
    ap.add_argument("--engine", choices=["pure", "ros"], default="pure")
    ap.add_argument("--mode", choices=["lockstep", "realtime"], default="lockstep", help="ros engine only")
    ap.add_argument("--duration", type=float, help="seconds per start (default 10)")
    ap.add_argument("--tolerance", type=float, default=0.1)
    ap.add_argument("--reach-within", type=float, default=5.0)
    ap.add_argument("--refine", action="store_true", help="continuous refinement between actions")
    ap.add_argument("--out", help="output directory for plots, results.json (and the bag)")
    args = ap.parse_args(argv)
    try:
        results, _, out, plant = evaluate(args.policy, args.plant, args.engine, args.mode, args.duration,
                                          args.tolerance, args.reach_within, args.refine, args.out)
    except (ArtifactError, EvaluateError, FileExistsError, FileNotFoundError, TimeoutError, RuntimeError) as err:
        print(f"evaluate: error: {err}", file=sys.stderr)
        return 2
    print(results_table(results, plant))
    print(f"Plots and results.json in {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
