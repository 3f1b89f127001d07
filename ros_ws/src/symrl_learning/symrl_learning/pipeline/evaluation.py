"""A policy judged in closed loop from a set of initial states: the pure engine. No ROS.

``evaluate_starts`` runs the policy on a plant's simulation model from each
start (core/rollout.py: the decision rule of the policy node, so a lockstep
run over ROS gives the same trajectory), ``evaluate_on_model`` on a symbolic
model from starts at rest (``run_on_model``, as selection runs it), and ``judge`` turns any closed-loop
record (from this engine or read back from ROS) into per-start figures by the
plant's criterion: reach the reward's reference within ``reach_within_s`` and
stay (tracking), or keep hopping (the hopper), with the plant's baseline
heuristic beside it where it has one.
"""

from __future__ import annotations

import numpy as np

from symrl_learning.core.narx import NarxLayout
from symrl_learning.core.policy import Decisions, Greedy, GreedyPolicy
from symrl_learning.core.rollout import ModelPlant, PhysicalPlant, Rollout, rewards_along, rollout
from symrl_learning.report.metrics import StartResult, keeps_hopping, settle_time, steady_state_error
from symrl_plants.heuristics import hopper_heuristic
from symrl_plants.specs import spec_of


class HopperEq13:
    """Eq. (13) of the paper as a controller: u from the body's last two heights."""

    layout = NarxLayout(("y1", "y2"), 2, 1)
    input_delay = 0

    def __init__(self):
        self._u = self.on(self.layout)

    @staticmethod
    def on(layout: NarxLayout):
        """Eq. (13) as a function of regressor rows of ``layout``, which must hold y1[k] and y1[k-1]."""
        names = layout.regressors
        missing = [n for n in ("y1[k]", "y1[k-1]") if n not in names]
        if missing:
            raise ValueError(f"the eq. (13) heuristic needs {missing} among the regressors {list(names)}")
        i, j = names.index("y1[k]"), names.index("y1[k-1]")
        return lambda xi: np.asarray(hopper_heuristic(xi[:, i], xi[:, j]), dtype=float)

    def decide(self, window) -> Decisions:
        u = self._u(window.regressor())  # at rest before the start: y1_{-1} = y1_0
        n = len(u)
        return Decisions(u, np.full(n, -1), np.full(n, np.nan), np.zeros(n, dtype=bool))


BASELINES = {"hopper_eq13": HopperEq13}


def judge(plant, policy: GreedyPolicy, starts, run: Rollout, tolerance: float = 0.1,
          reach_within_s: float = 5.0, baseline: Rollout | None = None) -> list[StartResult]:
    """Per-start figures of closed-loop runs of ``policy`` on ``plant`` (any engine)."""
    spec = spec_of(plant.name)
    criterion = spec.criterion if spec is not None else "settle"
    out_i = policy.reward.output_index
    reward = policy.reward.spec
    rewards = rewards_along(policy.reward, policy.layout, run.y, run.u)
    base = rewards_along(policy.reward, policy.layout, baseline.y, baseline.u) if baseline is not None else None
    results = []
    for i, x0 in enumerate(starts):
        y = run.y[i, :, out_i]
        err = reward.error(y)  # to the tracked reference; wrapped where the output is an angle
        settle = settle_time(run.t, err, tolerance)
        if criterion == "keeps_hopping":
            ok = keeps_hopping(y, plant.ts)
        else:
            ok = settle is not None and settle <= reach_within_s
        results.append(StartResult(list(map(float, x0)), settle, steady_state_error(err),
                                   float(np.sum(rewards[i])), ok,
                                   None if base is None else float(np.sum(base[i]))))
    return results


def evaluate_starts(plant, policy: GreedyPolicy, starts, duration_s: float, tolerance: float = 0.1,
                    reach_within_s: float = 5.0, refine: bool = False, safe_u: float = 0.0,
                    plant_delay: int = 0, start_at_rest: bool = False) -> tuple[list[StartResult], Rollout]:
    """The pure engine: the policy on the physical dynamics from each start (all at once).

    ``start_at_rest``: the controller's window starts full at each start (the starts are at rest), as
    the policy node's does with its parameter ``start_at_rest``; otherwise it sends the safe input while
    the window fills from the first samples."""
    n = int(round(duration_s / plant.ts))
    sim = PhysicalPlant(plant)
    run = rollout(sim, Greedy(policy, safe_u, refine), starts, n, plant_delay=plant_delay, at_rest=start_at_rest)
    spec = spec_of(plant.name)
    baseline = None
    if spec is not None and spec.baseline is not None:
        baseline = rollout(sim, BASELINES[spec.baseline](), starts, n, at_rest=True, keep_state=False)
    return judge(plant, policy, starts, run, tolerance, reach_within_s, baseline), run


def run_on_model(policy: GreedyPolicy, model, starts, n_steps: int, ts: float = 1.0, plant_name: str = "") -> Rollout:
    """The greedy policy on a symbolic ``model`` (its own, or another of the same plant) from each start's
    outputs at rest, as selection runs it."""
    return rollout(ModelPlant(policy.layout, model, ts, plant_name), Greedy(policy), starts, n_steps,
                   plant_delay=policy.input_delay, at_rest=True, keep_state=False)


def evaluate_on_model(plant_name: str, ts: float, model, policy: GreedyPolicy, starts, duration_s: float,
                      tolerance: float = 0.1, reach_within_s: float = 5.0) -> list[StartResult]:
    """The plant's criterion (``judge``) on a symbolic ``model`` of it, from starts at rest (``run_on_model``).
    It needs no simulator, so it serves a rig too; unlike the selection reward, it sees a limit cycle just
    wider than the tolerance (README, "Learning while controlling")."""
    run = run_on_model(policy, model, starts, int(round(duration_s / ts)), ts, plant_name)
    return judge(ModelPlant(policy.layout, model, ts, plant_name), policy, starts, run, tolerance, reach_within_s)
