"""evaluate: a policy file on a plant from a set of initial states.

    evaluate POLICY [--plant arm] [--engine pure|ros] [--mode lockstep|realtime]
             [--duration 5] [--tolerance 0.1] [--refine] [--out DIR]

Engines:
  pure  the policy on the physical dynamics in this process (fast);
  ros   the real plant_sim node, the real policy node and a recorder capturing
        the run, started as processes; this process resets the plant to each
        initial state and reads the measurements back.

It prints per initial state the time to reach and stay within the tolerance
of the reference, the steady-state error and the cumulative reward (the sum of
rho over the run), a summary beside the paper's claim, and writes PNG plots
(outputs, reference, and the input in a bottom panel) and results.json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from symrl_learning.artifacts import ArtifactError, write_json_atomic
from symrl_learning.closed_loop import Run, metrics, run_rewards
from symrl_learning.evaluation import StartResult, evaluate_starts, keeps_hopping, plot_runs
from symrl_learning.policy_file import check_policy_fits, load_policy
from symrl_plants.dynamics import make_plant

ARM_STARTS = [[i * math.pi / 8, 0.0] for i in range(1, 16) if i != 8] + [[0.0, 0.0], [math.pi, 0.0]]
DEFAULT_STARTS = {"arm": ARM_STARTS, "hopper": [[1.2, 0.0, 0.2, 0.0], [1.0, 0.0, 0.0, 0.0]]}
PAPER_CLAIM = {
    "arm": "reaches pi/4 (|alpha - pi/4| < 0.1 rad, and stays) within 5 s from all 16 starts",
    "hopper": "keeps hopping (from the default state and from a ground-contact start)",
}


def ros_engine(loaded, plant, starts, n_steps, mode, refine, out: Path):
    """Closed loop over ROS: plant_sim + policy + recorder processes, reset per start."""
    import rclpy
    from rclpy.node import Node
    from symrl_msgs.msg import Measurement
    from symrl_msgs.srv import Reset

    from symrl_learning.processes import NodeGroup, executable, ros_args

    bag = out / "bag"
    if bag.exists():
        raise FileExistsError(f"{bag} exists; choose another --out")
    with NodeGroup(out / "logs") as group:
        group.start("recorder", [executable("symrl_learning", "recorder"),
                                 *ros_args(output=str(bag), custom_data=[f"plant={plant.name}", "protocol=evaluate"])])
        group.start("policy", [executable("symrl_learning", "policy"),
                               *ros_args(policy=loaded.path, plant=plant.name, refine=refine)])
        group.start("plant_sim", [executable("symrl_plants", "plant_sim"),
                                  *ros_args(plant=plant.name, mode=mode, wait_for_subscribers=3,
                                            lockstep_timeout=2.0)])
        rclpy.init()
        node = Node("evaluate")
        episode: list = []
        state = {"recording": False}

        def on_meas(msg):
            if not state["recording"]:
                return
            if msg.step == 0 and episode:
                episode.clear()  # the reset's step 0 arrived after older samples
            if (not episode and msg.step == 0) or (episode and msg.step == episode[-1].step + 1):
                episode.append(msg)

        node.create_subscription(Measurement, "measurement", on_meas, 1000)
        client = node.create_client(Reset, "reset")
        runs = []
        try:
            deadline = time.monotonic() + 30
            while not client.wait_for_service(timeout_sec=0.5):
                group.check()
                if time.monotonic() > deadline:
                    raise TimeoutError("plant_sim's reset service did not appear within 30 s")
            for i, x0 in enumerate(starts):
                episode.clear()
                state["recording"] = True
                fut = client.call_async(Reset.Request(state=[float(v) for v in x0]))
                t_end = time.monotonic() + 60 + n_steps * plant.ts * 3
                while len(episode) <= n_steps:
                    rclpy.spin_once(node, timeout_sec=0.05)
                    group.check()
                    if time.monotonic() > t_end:
                        raise TimeoutError(f"start {i}: {len(episode)} of {n_steps + 1} samples came")
                state["recording"] = False
                if not fut.result().success:
                    raise RuntimeError(f"reset refused: {fut.result().message}")
                ep = episode[: n_steps + 1]
                y = np.array([m.y for m in ep])
                u = np.array([m.u_applied for m in ep[1:]])
                runs.append(Run(np.arange(n_steps + 1) * plant.ts, y, u, np.empty((0,))))
                print(f"[evaluate] ros: start {i + 1}/{len(starts)} done", file=sys.stderr, flush=True)
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    return runs, bag


def results_of(loaded, plant, starts, runs, tolerance, reach_within_s):
    spec = loaded.policy.reward.spec
    out_i = loaded.policy.reward.output_index
    res = []
    for x0, run in zip(starts, runs):
        m = metrics(run, out_i, spec.reference, tolerance, run_rewards(loaded.policy, run))
        ok = (keeps_hopping(run, out_i, plant.ts) if plant.name == "hopper"
              else m.settle_time is not None and m.settle_time <= reach_within_s)
        res.append(StartResult(list(map(float, x0)), m.settle_time, m.steady_state_error, m.cumulative_reward, ok))
    return res


def table(results, plant_name) -> str:
    lines = ["| initial state | reach & stay [s] | steady-state error | cumulative reward | ok |",
             "|---|---|---|---|---|"]
    for r in results:
        st = "never" if r.settle_time is None else f"{r.settle_time:.2f}"
        lines.append(f"| {np.round(r.initial_state, 3).tolist()} | {st} | {r.steady_state_error:.3g} | "
                     f"{r.cumulative_reward:.4g} | {'yes' if r.reached else 'NO'} |")
    ok = sum(r.reached for r in results)
    lines += ["", f"Summary: {ok} of {len(results)} starts ok. Paper: {PAPER_CLAIM.get(plant_name, '-')}."]
    return "\n".join(lines)


def evaluate(policy_path, plant_name=None, engine="pure", mode="lockstep", duration_s=None, tolerance=0.1,
             reach_within_s=5.0, refine=False, out=None, starts=None):
    loaded = load_policy(policy_path)
    plant_name = plant_name or loaded.plant
    check_policy_fits(loaded, plant_name)
    plant = make_plant("arm" if plant_name == "pendulum" else plant_name)
    starts = starts if starts is not None else DEFAULT_STARTS[plant.name]
    duration_s = duration_s or 10.0
    n_steps = int(round(duration_s / plant.ts))
    out = Path(out) if out else Path(f"evaluate-{plant.name}-{engine}")
    out.mkdir(parents=True, exist_ok=True)
    bag = None
    if engine == "pure":
        results, runs = evaluate_starts(plant, loaded.policy, starts, duration_s, tolerance, reach_within_s, refine)
    else:
        runs, bag = ros_engine(loaded, plant, starts, n_steps, mode, refine, out)
        results = results_of(loaded, plant, starts, runs, tolerance, reach_within_s)
    names = list(loaded.layout.outputs)
    ref = loaded.policy.reward.spec.reference
    for i in range(0, len(runs), 4):
        group = [(f"x0={np.round(starts[j][0], 2)}", runs[j]) for j in range(i, min(i + 4, len(runs)))]
        plot_runs(out / f"runs_{i // 4:02d}.png", group, names, ref,
                  title=f"{plant.name}, {engine} engine: policy {Path(loaded.path).name}")
    doc = {"policy": loaded.path, "sha256": loaded.sha256, "plant": plant.name, "engine": engine,
           "mode": mode if engine == "ros" else None, "duration_s": duration_s, "tolerance": tolerance,
           "refine": refine, "bag": str(bag) if bag else None, "results": [r.to_dict() for r in results],
           "trajectories": [{"y": r.y.tolist(), "u": r.u.tolist()} for r in runs]}
    write_json_atomic(out / "results.json", doc)
    return results, runs, out, plant.name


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
        results, _, out, plant = evaluate(args.policy, args.plant, args.engine, args.mode, args.duration, args.tolerance,
                                   args.reach_within, args.refine, args.out)
    except (ArtifactError, FileExistsError, FileNotFoundError, TimeoutError, RuntimeError) as err:
        print(f"evaluate: error: {err}", file=sys.stderr)
        return 2
    print(table(results, plant))
    print(f"Plots and results.json in {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
