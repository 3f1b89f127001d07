"""The plants of symrl, one spec each: the facts every part reads (no ROS import).

A spec holds what a plant is to the rest of the stack: its name, sampling
period Ts, input limits, the paper's discrete action set, the names of its
measured outputs (and which of them are angles), the initial states the paper
evaluates from, and, where there is one, its simulation model (dynamics.py).
The learner, the policy-file checks, evaluate, plant_sim, the pendulum driver's
defaults, the rig workflow and the benchmarks all read these; nothing else
writes a plant's Ts or limits down again.

A plant that is not here (a user's own) is described by its learn config.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from symrl_plants.dynamics import ArmPlant, CartPolePlant, HopperPlant, Plant
from symrl_plants.heuristics import HEURISTICS


@dataclass(frozen=True)
class PlantSpec:
    name: str
    ts: float  # sampling period, s
    u_min: float
    u_max: float
    actions: tuple[float, ...]  # the paper's discrete action set U
    outputs: tuple[str, ...]  # measured outputs, in Measurement.y order
    angles: tuple[str, ...] = ()  # outputs that are angles (period 2 pi)
    starts: tuple[tuple[float, ...], ...] = ()  # evaluation initial states (the model's state vector)
    model: type[Plant] | None = None  # simulation model; None: a rig, no model
    # How a closed-loop run counts as a success: "settle" (reach the reward's
    # reference and stay) or "keeps_hopping" (the hopper's goal, section III-A).
    criterion: str = "settle"
    baseline: str | None = None  # a heuristic controller to compare with (heuristics.py)
    free_run_start: tuple[float, ...] | None = None  # the model-vs-plant free run under u = 0 (Figs. 3, 6)
    # Outputs a run must keep strictly inside, (name, low, high): a run that reaches one fails (the
    # cart-pole's end stops).
    output_limits: tuple[tuple[str, float, float], ...] = ()
    summary: str = ""

    def __post_init__(self):
        if not (self.ts > 0 and self.u_min < self.u_max):
            raise ValueError(f"plant spec {self.name}: needs ts > 0 and u_min < u_max")
        if not all(self.u_min <= a <= self.u_max for a in self.actions):
            raise ValueError(f"plant spec {self.name}: actions {self.actions} leave [{self.u_min}, {self.u_max}]")
        if self.criterion not in ("settle", "keeps_hopping"):
            raise ValueError(f"plant spec {self.name}: criterion {self.criterion!r} is not settle or keeps_hopping")
        if not set(self.angles) <= set(self.outputs):
            raise ValueError(f"plant spec {self.name}: angles {self.angles} are not all outputs {self.outputs}")
        if not {name for name, _, _ in self.output_limits} <= set(self.outputs):
            raise ValueError(f"plant spec {self.name}: output_limits {self.output_limits} name non-outputs")
        if self.baseline is not None and self.baseline not in HEURISTICS:
            raise ValueError(f"plant spec {self.name}: baseline {self.baseline!r} is not a heuristic "
                             f"{sorted(HEURISTICS)}")

    def simulator(self, **overrides) -> Plant:
        """The simulation model with the spec's facts (and parameter overrides)."""
        if self.model is None:
            raise ValueError(f"plant {self.name!r} has no simulation model (it is a rig)")
        known = set(self.model.__dataclass_fields__)
        bad = sorted(set(overrides) - known)
        if bad:
            raise ValueError(f"plant {self.name!r} has no parameter(s) {bad}; known: {sorted(known)}")
        facts = dict(name=self.name, ts=self.ts, output_names=self.outputs, u_min=self.u_min, u_max=self.u_max)
        return self.model(**{**facts, **overrides})


# Eq. (16) of the paper, then 0 and pi: the arm's 16 initial angles, at rest.
ARM_STARTS = tuple((i * math.pi / 8, 0.0) for i in range(1, 16) if i != 8) + ((0.0, 0.0), (math.pi, 0.0))
# Section III-C: 16 angles evenly around the circle; Fig. 8 adds -pi.
PENDULUM_STARTS = ((0.0, 0.0), (-math.pi, 0.0)) + tuple((i * 2 * math.pi / 16, 0.0) for i in range(16))

ARM = PlantSpec(
    name="arm", ts=0.05, u_min=-5.0, u_max=5.0, actions=tuple(float(v) for v in range(-5, 6)),
    outputs=("alpha",), angles=("alpha",), starts=ARM_STARTS, model=ArmPlant, free_run_start=(math.pi / 2, 0.0),
    summary="1-DOF robot arm, eq. (14); u in V",
)
HOPPER = PlantSpec(
    name="hopper", ts=0.002, u_min=-200.0, u_max=200.0, actions=(-200.0, -100.0, 0.0, 100.0, 200.0),
    outputs=("y1", "y2"), starts=((1.2, 0.0, 0.2, 0.0), (1.0, 0.0, 0.0, 0.0)), model=HopperPlant,
    criterion="keeps_hopping", baseline="hopper_eq13", free_run_start=(1.2, 0.0, 0.2, 0.0),
    summary="hopping robot, eqs. (9)-(11); u: stiffness added to the spring, kg s^-2",
)
PENDULUM = PlantSpec(
    name="pendulum", ts=0.05, u_min=-5.0, u_max=5.0, actions=tuple(float(v) for v in range(-5, 6)),
    outputs=("alpha",), angles=("alpha",), starts=PENDULUM_STARTS, model=None,
    summary="the real inverted pendulum through symrl_pendulum_driver (no model is used: section III-C)",
)

# PILCO's starts (Deisenroth & Rasmussen 2011): the state drawn from N(0, 0.1^2 I) around hanging at rest;
# 100 of them, from a fixed seed.
CARTPOLE_STARTS = tuple(tuple(float(v) for v in row) for row in np.random.default_rng(26).normal(0.0, 0.1, (100, 4)))
CARTPOLE = PlantSpec(
    name="cartpole", ts=0.05, u_min=-10.0, u_max=10.0, actions=(-10.0, -6.0, -3.0, -1.0, 0.0, 1.0, 3.0, 6.0, 10.0),
    outputs=("x", "theta"), angles=("theta",), starts=CARTPOLE_STARTS, model=CartPolePlant,
    free_run_start=(0.0, 0.0, 3.0, 0.0), output_limits=(("x", -CartPolePlant.track, CartPolePlant.track),),
    summary="cart-pole after PILCO's (issue 26); u: force on the cart, N; theta = 0 hanging, pi upright",
)

SPECS: dict[str, PlantSpec] = {s.name: s for s in (ARM, HOPPER, PENDULUM, CARTPOLE)}


def spec_of(name: str) -> PlantSpec | None:
    """The spec of one of the project's plants, or None for any other name."""
    return SPECS.get(name)


def parse_physics(name: str, entries) -> dict[str, float]:
    """Physical parameter overrides from "key=value" entries (plant_sim's ``physics``, evaluate's
    --physics): ValueError naming an unknown key, a value that is not a number, or one out of range."""
    spec = SPECS.get(name)
    if spec is None or spec.model is None:
        raise ValueError(f"plant {name!r} has no simulation model, so no physical parameters")
    known = spec.simulator().physics()
    out = {}
    for entry in entries or ():
        key, sep, text = str(entry).partition("=")
        key = key.strip()
        if not sep or key not in known:
            raise ValueError(f"physics: {entry!r} is not key=value with a parameter of the {name} "
                             f"({', '.join(f'{k}={v:g}' for k, v in known.items())})")
        try:
            out[key] = float(text)
        except ValueError:
            raise ValueError(f"physics: {key}: {text!r} is not a number") from None
    spec.simulator(**out)  # range checks, with the parameter's name
    return out


def make_plant(name: str, **overrides) -> Plant:
    """The simulation model of a plant by name, with optional parameter overrides."""
    spec = SPECS.get(name)
    if spec is None or spec.model is None:
        simulated = sorted(n for n, s in SPECS.items() if s.model is not None)
        why = "it is a rig without a model" if spec is not None else "unknown plant"
        raise ValueError(f"no simulation model for plant {name!r} ({why}); simulated plants: {simulated}")
    return spec.simulator(**overrides)
