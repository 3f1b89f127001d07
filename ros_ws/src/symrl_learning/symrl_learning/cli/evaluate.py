"""evaluate: a policy file on a plant from a set of initial states.

    evaluate POLICY [--plant arm] [--engine pure|ros] [--mode lockstep|realtime]
             [--duration 10] [--tolerance 0.1] [--reach-within 5] [--start-at-rest] [--refine] [--out DIR]
             [--physics KEY=VALUE ...] [--attach [--namespace NS] [--starts JSON | --free N [--rest-s 5]]]

Engines:
  pure  the policy on the plant's simulation model in this process (fast);
  ros   the real policy node and a recorder capturing the run, started as
        processes, on plant_sim (started too), or with --attach on a plant
        that is already running (a node of your own, the pendulum driver):
        its measurement, command and reset, in --namespace.

--physics m=0.066 changes a physical parameter of the simulated plant (both
engines; plant_sim gets it as its ``physics`` parameter): a policy judged on a
plant that differs from the one it was learnt on.

Starts: the plant spec's (the paper's), or --starts '[[0.5, 0.0], ...]' (the
states the plant's reset service takes). A rig that cannot be reset: --free N
runs, each from where the plant comes to rest with the safe input held for
--rest-s seconds (the policy node is stopped meanwhile).

The pure engine needs the plant's simulation model (symrl_plants.specs); a
policy for a plant without one is refused, not run on another plant's model.

It prints per initial state the time to reach and stay within the tolerance
of the reference, the steady-state error and the cumulative reward (the sum of
rho over the run), a summary beside the paper's claim, and writes PNG plots
(outputs, reference, and the input in a bottom panel) and results.json.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from symrl_learning.core.criterion import Criterion
from symrl_learning.core.rollout import Rollout
from symrl_learning.io.jsonfile import ArtifactError, write_json_atomic
from symrl_learning.io.policy_file import check_policy_fits, load_policy
from symrl_learning.pipeline.evaluation import RosRun, evaluate_starts, judge
from symrl_learning.report.metrics import StartResult
from symrl_learning.report.paper import is_paper_task
from symrl_learning.report.plots import plot_runs
from symrl_learning.report.summary import results_table
from symrl_plants.specs import parse_physics, spec_of


class EvaluateError(ValueError):
    pass


@dataclass(frozen=True)
class PlantInfo:
    """What judging a run needs of a plant without a simulation model: its name and Ts."""

    name: str
    ts: float


@dataclass(frozen=True)
class Evaluation:
    """What ``evaluate`` gives: per-start figures, the runs, where it wrote them, the plant's name."""

    results: list[StartResult]
    run: Rollout
    out: Path
    plant: str


def evaluate(policy_path, plant_name=None, engine="pure", criterion: Criterion = Criterion(duration_s=10.0), *,
             ros: RosRun = RosRun(), refine=False, out=None, starts=None, physics=()) -> Evaluation:
    """``criterion``: the runs' length and how a start is judged (its ``input_delay`` is the simulated
    plant's, the pure engine's); ``ros``: how the ros engine runs; see the module's docstring."""
    loaded = load_policy(policy_path)
    plant_name = plant_name or loaded.plant
    check_policy_fits(loaded, plant_name)
    spec = spec_of(plant_name)
    if (ros.attach or ros.free_runs) and engine != "ros":
        raise EvaluateError("--attach and --free need --engine ros (they run the policy node on a running plant)")
    if not ros.attach and (spec is None or spec.model is None):
        raise EvaluateError(f"plant {plant_name!r} has no simulation model in symrl_plants, so there is "
                            "nothing to evaluate the policy on here; run it on the plant itself with "
                            "--engine ros --attach")
    if physics and (ros.attach or spec is None or spec.model is None):
        raise EvaluateError("--physics changes a simulated plant; an attached plant has its own")
    overrides = parse_physics(plant_name, physics) if physics else {}
    plant = (spec.simulator(**overrides) if spec is not None and spec.model is not None
             else PlantInfo(plant_name, loaded.ts))
    starts = _starts_of(plant_name, spec, starts, ros.free_runs)
    out = Path(out) if out else Path(f"evaluate-{plant.name}-{engine}")
    out.mkdir(parents=True, exist_ok=True)
    bag = None
    if engine == "pure":
        results, run = evaluate_starts(plant, loaded.policy, starts, criterion, refine)
    else:
        from symrl_learning.nodes.evaluator import run_on_ros  # rclpy only for this engine

        run, bag = run_on_ros(loaded, plant.name, plant.ts, starts, criterion, out, ros, refine=refine,
                              physics=list(physics))
        if ros.free_runs:  # each free run starts where the plant rested: that sample is its start
            starts = [list(map(float, run.y[i, 0])) for i in range(len(run))]
        results = judge(plant, loaded.policy, starts, run, criterion)
    _plot(out, loaded, plant.name, engine, starts, run)
    doc = {"policy": loaded.path, "sha256": loaded.sha256, "plant": plant.name, "engine": engine,
           "mode": ros.mode if engine == "ros" and not ros.attach else None, "attach": ros.attach,
           "namespace": ros.namespace, "free_runs": ros.free_runs, "physics": overrides,
           "duration_s": criterion.duration_s, "tolerance": criterion.tolerance, "refine": refine,
           "start_at_rest": criterion.start_at_rest, "bag": str(bag) if bag else None,
           "results": [r.to_dict() for r in results],
           "trajectories": [{"y": run.y[i].tolist(), "u": run.u[i].tolist()} for i in range(len(run))]}
    write_json_atomic(out / "results.json", doc)
    return Evaluation(results, run, out, plant.name)


def _starts_of(plant_name: str, spec, starts, free_runs: int) -> list:
    """The runs' starts: those given, else the plant spec's; NaN placeholders for free runs."""
    if free_runs:
        return [[float("nan")]] * free_runs
    if starts is None:
        if spec is None or not spec.starts:
            raise EvaluateError(f"plant {plant_name!r} has no default starts: give --starts (states for its "
                                "reset service) or --free N")
        starts = spec.starts
    return [list(map(float, s)) for s in starts]


def _plot(out: Path, loaded, plant_name: str, engine: str, starts, run) -> None:
    """The runs, four to a PNG: outputs, reference and the input."""
    names = list(loaded.layout.outputs)
    ref = loaded.policy.reward.spec.reference
    for i in range(0, len(run), 4):
        group = [(f"x0={np.round(starts[j][0], 2)}", run.t, run.y[j], run.u[j]) for j in range(i, min(i + 4, len(run)))]
        plot_runs(out / f"runs_{i // 4:02d}.png", group, names, ref,
                  title=f"{plant_name}, {engine} engine: policy {Path(loaded.path).name}")


def _starts(text):
    try:
        value = json.loads(text)
        if isinstance(value, list) and value and all(isinstance(s, list) and s for s in value):
            return [[float(v) for v in s] for s in value]
    except (ValueError, TypeError):
        pass
    raise argparse.ArgumentTypeError(f"--starts must be a JSON list of state vectors, e.g. [[0.5, 0.0]], got {text!r}")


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
    ap.add_argument("--start-at-rest", action="store_true",
                    help="the controller decides from each start's first sample, as if the plant rested there "
                         "(the starts are at rest; the policy node's start_at_rest) instead of sending the safe "
                         "input while its window fills")
    ap.add_argument("--out", help="output directory for plots, results.json (and the bag)")
    ap.add_argument("--attach", action="store_true", help="ros engine: use a plant that is already running")
    ap.add_argument("--namespace", default="", help="--attach: the plant's namespace (e.g. /rig)")
    ap.add_argument("--starts", type=_starts, help="start states for the plant's reset service, as JSON")
    ap.add_argument("--free", type=int, default=0, metavar="N", help="N free runs instead of resets (a rig)")
    ap.add_argument("--rest-s", type=float, default=5.0, help="--free: seconds of safe input before each run")
    ap.add_argument("--physics", action="append", default=[], metavar="KEY=VALUE",
                    help="a physical parameter of the simulated plant (repeatable), e.g. m=0.066")
    args = ap.parse_args(argv)
    if args.free and args.starts:
        ap.error("--free and --starts exclude each other: a free run starts where the plant rests")
    if args.free < 0 or args.rest_s < 0:
        ap.error("--free and --rest-s must be >= 0")
    try:
        criterion = Criterion(duration_s=args.duration or 10.0, tolerance=args.tolerance,
                              reach_within_s=args.reach_within, start_at_rest=args.start_at_rest)
        ros = RosRun(mode=args.mode, attach=args.attach, namespace=args.namespace, free_runs=args.free,
                     rest_s=args.rest_s)
        done = evaluate(args.policy, args.plant, args.engine, criterion, ros=ros, refine=args.refine, out=args.out,
                        starts=args.starts, physics=args.physics)
    except (ArtifactError, EvaluateError, ValueError, FileExistsError, FileNotFoundError, TimeoutError,
            RuntimeError) as err:
        print(f"evaluate: error: {err}", file=sys.stderr)
        return 2
    loaded = load_policy(args.policy)
    print(results_table(done.results, done.plant,
                        is_paper_task(done.plant, loaded.policy.reward.spec, loaded.policy.actions)))
    print(f"Plots and results.json in {done.out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
