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

from dataclasses import dataclass

import numpy as np

from symrl_learning.core.criterion import Criterion
from symrl_learning.core.narx import NarxLayout
from symrl_learning.core.policy import Decisions, Greedy, GreedyPolicy
from symrl_learning.core.rollout import ModelPlant, PhysicalPlant, Rollout, rewards_along, rollout
from symrl_learning.report.metrics import StartResult, keeps_hopping, settle_time, steady_state_error
from symrl_plants.heuristics import HEURISTICS
from symrl_plants.specs import spec_of


class HeuristicController:
    """A feedback heuristic of symrl_plants.heuristics (a plant spec's ``baseline``: the hopper's eq. 13)
    as a controller on regressor rows: u from the output's last two samples."""

    input_delay = 0

    def __init__(self, name: str, layout: NarxLayout):
        self.layout = layout
        self._u = self.on(name, layout)

    @staticmethod
    def on(name: str, layout: NarxLayout):
        """The heuristic as a function of regressor rows of ``layout``, which must hold its output's
        lags k and k-1."""
        rule = HEURISTICS[name]
        names = layout.regressors
        need = [f"{rule.output}[k]", f"{rule.output}[k-1]"]
        missing = [n for n in need if n not in names]
        if missing:
            raise ValueError(f"the {name} heuristic needs {missing} among the regressors {list(names)}")
        i, j = (names.index(n) for n in need)
        return lambda xi: np.asarray(rule(xi[:, i], xi[:, j]), dtype=float)

    def decide(self, window) -> Decisions:
        u = self._u(window.regressor())  # at rest before the start: y_{-1} = y_0
        n = len(u)
        return Decisions(u, np.full(n, -1), np.full(n, np.nan), np.zeros(n, dtype=bool))


def baseline_controller(spec) -> HeuristicController:
    """The plant's baseline heuristic on the smallest layout that holds it (its outputs, two lags)."""
    return HeuristicController(spec.baseline, NarxLayout(tuple(spec.outputs), 2, 1))



@dataclass(frozen=True)
class RosRun:
    """How ``evaluate --engine ros`` runs the policy node (nodes/evaluator.py): the plant_sim it starts in
    ``mode``, or a running plant (``attach``) in ``namespace``, from its resets or in ``free_runs`` runs,
    each after ``rest_s`` seconds of the safe input."""

    mode: str = "lockstep"
    attach: bool = False
    namespace: str = ""
    free_runs: int = 0
    rest_s: float = 5.0


def judge(plant, policy: GreedyPolicy, starts, run: Rollout, criterion: Criterion = Criterion(),
          baseline: Rollout | None = None) -> list[StartResult]:
    """Per-start figures of closed-loop runs of ``policy`` on ``plant`` (any engine), by ``criterion``'s
    tolerance and reach time (the hopper: whether it keeps hopping); a run that leaves the criterion's or
    the plant spec's output limits fails."""
    spec = spec_of(plant.name)
    hopping = spec is not None and spec.criterion == "keeps_hopping"
    if spec is not None:
        criterion = criterion.with_limits(spec.output_limits)
    inside = criterion.inside(policy.layout.outputs, run.y)
    out_i = policy.reward.output_index
    reward = policy.reward.spec
    rewards = rewards_along(policy.reward, policy.layout, run.y, run.u)
    base = rewards_along(policy.reward, policy.layout, baseline.y, baseline.u) if baseline is not None else None
    results = []
    for i, x0 in enumerate(starts):
        y = run.y[i, :, out_i]
        err = reward.error(y)  # to the tracked reference; wrapped where the output is an angle
        settle = settle_time(run.t, err, criterion.tolerance)
        ok = bool(inside[i]) and (keeps_hopping(y, plant.ts) if hopping else criterion.reached(settle))
        results.append(StartResult(list(map(float, x0)), settle, steady_state_error(err),
                                   float(np.sum(rewards[i])), ok,
                                   None if base is None else float(np.sum(base[i]))))
    return results


def evaluate_starts(plant, policy: GreedyPolicy, starts, criterion: Criterion, refine: bool = False,
                    safe_input: float = 0.0) -> tuple[list[StartResult], Rollout]:
    """The pure engine: the policy on the physical dynamics from each start (all at once), run and judged
    by ``criterion`` (its duration, the plant's actuation delay, whether the controller's window starts
    full at each start as the policy node's does with ``start_at_rest``)."""
    n = criterion.steps(plant.ts)
    sim = PhysicalPlant(plant)
    run = rollout(sim, Greedy(policy, safe_input, refine), starts, n, plant_delay=criterion.input_delay,
                  start_at_rest=criterion.start_at_rest)
    spec = spec_of(plant.name)
    baseline = None
    if spec is not None and spec.baseline is not None:
        baseline = rollout(sim, baseline_controller(spec), starts, n, start_at_rest=True, keep_state=False)
    return judge(plant, policy, starts, run, criterion, baseline), run


def run_on_model(policy: GreedyPolicy, model, starts, n_steps: int, ts: float = 1.0, plant_name: str = "") -> Rollout:
    """The greedy policy on a symbolic ``model`` (its own, or another of the same plant) from each start's
    outputs at rest, as selection runs it."""
    return rollout(ModelPlant(policy.layout, model, ts, plant_name), Greedy(policy), starts, n_steps,
                   plant_delay=policy.input_delay, start_at_rest=True, keep_state=False)


def evaluate_on_model(plant_name: str, ts: float, model, policy: GreedyPolicy, starts,
                      criterion: Criterion) -> list[StartResult]:
    """``criterion`` (``judge``) on a symbolic ``model`` of the plant, from starts at rest (``run_on_model``).
    It needs no simulator, so it serves a rig too; unlike the selection reward, it sees a limit cycle just
    wider than the tolerance (docs/design/online-learning.md)."""
    run = run_on_model(policy, model, starts, criterion.steps(ts), ts, plant_name)
    return judge(ModelPlant(policy.layout, model, ts, plant_name), policy, starts, run, criterion)
