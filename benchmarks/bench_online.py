#!/usr/bin/env python3
"""Learning while controlling (issue: online), adaptation figures: a policy learnt on the nominal arm
adapted to an arm off nominal from closed-loop batches, judged on the changed plant from the 16 paper
starts (reach pi/4 within 5 s and stay); with --config, any simulated plant's task, judged by that config's
physical check (learn_cartpole.yaml: a cart-pole off nominal, --physics l=0.66 ...).

  source scripts/env.sh
  python benchmarks/bench_online.py --policy out/arm/learn/policy.json --bag out/arm/bag [--physics m=0.066]
  python benchmarks/bench_online.py --from-nothing [--physics m=0.066]   # protocol_arm_short.yaml first
  python benchmarks/bench_online.py --preset tiny    # a smoke run: from nothing, learn_arm.yaml's tiny preset,
                                                     # 2.5 s episodes, one batch of one

The loop is the online learner's (pipeline/online.py: relearn, accept), the collection its
closed loop on the plant's simulation model: per batch, episodes of ``--episode-s`` from starts drawn
at random (a simulator may reset between episodes), the current policy's decisions with an epsilon of
random actions (the policy node's ``exploration``). In lockstep the ROS loop gives the same
trajectories bit for bit (tests/test_arm_story.py), so this measures what the online node would learn,
without its wall time on the ROS side. Printed per batch: samples so far, the held-out one-step errors,
the candidate's and the current policy's rewards on the new model, swapped or not, and the current
policy's starts reached and median steady-state error on the changed plant, with the relearn's wall time.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import common
import numpy as np
from rclpy.serialization import serialize_message
from symrl_msgs.msg import Measurement

from symrl_learning.core.policy import Greedy
from symrl_learning.core.rollout import PhysicalPlant, rollout
from symrl_learning.io.bags import BagWriter
from symrl_learning.io.excitation_protocol import load_protocol
from symrl_learning.io.learn_config import load_config
from symrl_learning.io.policy_file import load_policy
from symrl_learning.parallel import make_executor
from symrl_learning.pipeline.evaluation import evaluate_starts
from symrl_learning.pipeline.learn import LearnError, learn
from symrl_learning.pipeline.online import DATA_RULES, OnlineSettings, accept, relearn
from symrl_plants.specs import parse_physics, spec_of


class Explore:
    """The greedy policy with an epsilon of random actions of its set (as the policy node's exploration)."""

    def __init__(self, policy, epsilon: float, rng):
        self.inner, self.epsilon, self.rng = Greedy(policy), epsilon, rng
        self.actions = np.asarray(policy.actions, dtype=float)
        self.layout, self.input_delay = policy.layout, policy.input_delay

    def decide(self, window):
        d = self.inner.decide(window)
        flip = self.rng.random(len(d.u)) < self.epsilon
        d.u[flip] = self.rng.choice(self.actions, int(flip.sum()))
        return d


def write_batch(path: Path, run, names, ts: float, plant: str) -> int:
    """The runs as Measurement messages, as plant_sim publishes them (step since the reset, u_applied)."""
    t_ns, n = 0, 0
    with BagWriter(path, {"plant": plant, "protocol": "online"}) as bag:
        bag.add_topic("/measurement", "symrl_msgs/msg/Measurement")
        for i in range(len(run)):
            for k in range(run.y.shape[1]):
                msg = Measurement(step=k, names=list(names), y=[float(v) for v in run.y[i, k]],
                                  u_applied=float(run.u[i, k - 1]) if k else 0.0)
                t_ns += int(ts * 1e9)
                bag.write("/measurement", t_ns, serialize_message(msg))
                n += 1
    return n


def excite(path: Path, plant, protocol: Path, seed: int) -> int:
    """The protocol on the plant's simulation model, into a bag as plant_sim and the excitation node record it."""
    proto = load_protocol(protocol, seed)
    t_ns, n = 0, 0
    with BagWriter(path, {"plant": plant.name, "protocol": proto.name}) as bag:
        bag.add_topic("/measurement", "symrl_msgs/msg/Measurement")
        for ep in proto.episodes:
            x = plant.check_state(plant.default_state if ep.reset in (None, "default") else ep.reset)
            history, u_applied = [], 0.0
            for k in range(ep.steps + 1):
                y = plant.output(x)
                history.append(y)
                msg = Measurement(step=k, names=list(plant.output_names), y=[float(v) for v in y], u_applied=u_applied)
                bag.write("/measurement", t_ns, serialize_message(msg))
                t_ns += int(plant.ts * 1e9)
                n += 1
                if k < ep.steps:
                    u_applied = plant.saturate(ep.input_for(k, plant.output_names, history))
                    x = plant.step(x, u_applied)
    return n


def batch_starts(plant, spec, rng, n: int) -> np.ndarray:
    """n starts at rest: the plant's default state with each angle drawn anywhere on the circle (the arm: its
    angle; the cart-pole: the pole, the cart at the centre)."""
    x = np.tile(np.asarray(plant.default_state, dtype=float), (n, 1))
    for name in spec.angles:
        x[:, plant.output_index[list(spec.outputs).index(name)]] = rng.uniform(-np.pi, np.pi, n)
    return x


def judge(plant, cfg, path):
    res, _ = evaluate_starts(plant, load_policy(path).policy, cfg.check.initial_states, cfg.criterion)
    return sum(r.reached for r in res), float(np.median([r.steady_state_error for r in res]))


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", help="the nominal policy (e.g. the demo's)")
    ap.add_argument("--from-nothing", action="store_true", help="no policy: the short protocol "
                    "(protocol_arm_short.yaml, 396 samples) on the changed plant, learnt at the preset, then the loop "
                    "(its samples count toward --max-samples)")
    ap.add_argument("--bag", action="append", default=[], help="the recording it was learnt from (base bags)")
    ap.add_argument("--physics", action="append", default=[], help="KEY=VALUE of the changed plant (default m=0.066)")
    ap.add_argument("--config", help="the learn config (default: symrl_learning's learn_arm.yaml)")
    common.add_preset(ap, "small", learn=True)
    ap.add_argument("--batch-samples", type=int, help="samples per batch (default 200; --preset tiny: 51)")
    ap.add_argument("--max-samples", type=int, help="closed-loop samples in all (default 600; --from-nothing: 1000 "
                    "with the excitation; --preset tiny: 450)")
    ap.add_argument("--episode-s", type=float, help="seconds per episode (default 5; --preset tiny: 2.5)")
    ap.add_argument("--exploration", type=float, default=0.1)
    ap.add_argument("--rule", choices=DATA_RULES, default=OnlineSettings.data_rule)
    ap.add_argument("--recent-weight", type=float, default=OnlineSettings.recent_weight)
    ap.add_argument("--cold", action="store_true", help="value iteration from 0, not from the current V")
    ap.add_argument("--fresh-populations", action="store_true",
                    help="every relearn's model runs start afresh, not from the last relearn's populations")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="write the curve here")
    ap.add_argument("--keep", metavar="DIR", help="keep the bags and candidates here (a new or empty directory)")
    return ap


def parse_args(argv=None):
    ap = parser()
    args = ap.parse_args(argv)
    if args.preset == common.TINY and not args.policy:
        args.from_nothing = True
    if bool(args.policy) == bool(args.from_nothing):
        ap.error("give --policy (adaptation) or --from-nothing")
    args.config = args.config or str(common.config_dir() / "learn_arm.yaml")
    return common.sized(args, {"batch_samples": 200, "episode_s": 5.0,
                               "max_samples": 1000 if args.from_nothing else 600},
                        {"batch_samples": 51, "episode_s": 2.5, "max_samples": 450}), ap


def main(argv=None) -> int:
    args, ap = parse_args(argv)
    common.print_machine()
    cfg = load_config(args.config, args.preset)
    physics = parse_physics(cfg.plant, args.physics or ["m=0.066"])
    plant = spec_of(cfg.plant).simulator(**physics)
    rng = np.random.default_rng(args.seed)
    ep_steps = int(round(args.episode_s / cfg.ts))
    per_batch = max(1, args.batch_samples // (ep_steps + 1))
    settings = OnlineSettings(args.rule, args.recent_weight, warm_start=not args.cold,
                              warm_populations=not args.fresh_populations)
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_online_"))
    root.mkdir(parents=True, exist_ok=True)
    if any(root.iterdir()):
        ap.error(f"--keep {root}: not empty")
    samples = 0
    if args.from_nothing:
        bag = root / "excitation"
        samples = excite(bag, plant, Path(args.config).with_name("protocol_arm_short.yaml"), args.seed)
        learn([bag], cfg, root / "initial", args.jobs)
        args.policy, args.bag = str(root / "initial" / "policy.json"), [str(bag)]
        print(f"from nothing: {samples} samples of excitation on the plant ({physics}), learnt at preset {args.preset}",
              flush=True)
    current = str(Path(args.policy).resolve())
    reached, sse = judge(plant, cfg, current)
    print(f"plant {cfg.plant} with {physics}; preset {args.preset}, rule {args.rule}, "
          f"{'cold' if args.cold else 'warm'} V, {'fresh' if args.fresh_populations else 'continued'} populations, "
          f"batches of {per_batch} x {ep_steps + 1} samples, "
          f"epsilon {args.exploration}, seed {args.seed}", flush=True)
    n_starts = len(cfg.check.initial_states)
    print(f"batch 0: {samples} samples, {'the excitation' if args.from_nothing else 'nominal'} policy: {reached}/{n_starts} "
          f"starts, median steady-state error {sse:.3f} rad", flush=True)
    curve = [{"batch": 0, "samples": samples, "reached": reached, "sse": sse}]
    batches, t0 = [], time.monotonic()
    with make_executor(args.jobs) as executor:
        out = root / "loop"
        out.mkdir()
        b = 0
        while samples + per_batch * (ep_steps + 1) <= args.max_samples:
            b += 1
            # Starts at rest anywhere on the circle (a simulator may reset between episodes).
            starts = batch_starts(plant, spec_of(cfg.plant), rng, per_batch)
            run = rollout(PhysicalPlant(plant), Explore(load_policy(current).policy, args.exploration, rng),
                          starts, ep_steps)
            samples += write_batch(out / f"batch_{b:04d}", run, cfg.layout.outputs, cfg.ts, cfg.plant)
            batches.append(out / f"batch_{b:04d}")
            t = time.monotonic()
            try:
                fig = relearn(cfg, args.bag, batches, current, out, b, executor, settings)
            except LearnError as err:  # as the online node does: the current policy stays
                print(f"batch {b}: {samples} samples, relearn failed ({err}): kept", flush=True)
                continue
            wall = time.monotonic() - t
            ok, why = accept(fig)
            if ok:
                current = fig["candidate"]
            reached, sse = judge(plant, cfg, current)
            # A refused candidate judged too: what the acceptance rule kept out (or should have let in).
            cand_reached, cand_sse = (reached, sse) if ok else judge(plant, cfg, fig["candidate"])
            row = {"batch": b, "samples": samples, "swapped": ok, "why": why, "reached": reached, "sse": sse,
                   "candidate_reached": cand_reached, "candidate_sse": cand_sse,
                   "relearn_s": wall, **{k: fig.get(k) for k in ("candidate_reward", "current_reward",
                                                                  "candidate_rmse_held_out", "current_rmse_held_out",
                                                                  "candidate_reward_on_current",
                                                                  "current_reward_on_current",
                                                                  "candidate_reached_on_new", "current_reached_on_new",
                                                                  "model_start")}}
            curve.append(row)
            print(f"batch {b}: {samples} samples, held-out error {fig['candidate_rmse_held_out']:.3g} "
                  f"(current {fig['current_rmse_held_out']:.3g}), candidate reward {fig['candidate_reward']:.4g} "
                  f"(current {fig['current_reward']:.4g}; on the current model {fig['candidate_reward_on_current']:.4g} "
                  f"against {fig['current_reward_on_current']:.4g}): {'SWAPPED' if ok else 'kept'}; "
                  f"{reached}/{n_starts} starts, median steady-state error {sse:.3f} rad"
                  + ("" if ok else f" (the candidate: {cand_reached}/{n_starts}, {cand_sse:.3f} rad; {why})")
                  + f"; relearn {wall:.0f} s", flush=True)
    first = next((r for r in curve if r["reached"] == n_starts), None)
    every = f"{n_starts}/{n_starts}"
    print(f"{every} after {first['samples']} samples{' in all (the excitation included)' if args.from_nothing else ' of closed loop'}"
          if first else
          f"{every} not reached within {samples} samples (best {max(r['reached'] for r in curve)}/{n_starts})",
          f"(target: {every} within {'1000 samples in all' if args.from_nothing else '600 samples'}); "
          f"total {time.monotonic() - t0:.0f} s", flush=True)
    if not args.keep:
        shutil.rmtree(root)
    if args.json:
        Path(args.json).write_text(json.dumps(curve, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
