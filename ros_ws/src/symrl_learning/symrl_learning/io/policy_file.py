"""``policy.json`` (format ``symrl.policy/1``): what the policy node loads. No ROS.

    {"format": "symrl.policy/1",
     "plant": "arm", "ts": 0.05,
     "input_limits": [-5.0, 5.0],   # optional: the plant's input range (the learn config's)
     "model": {<a whole symrl.model/1 document, inline>},
     "value": {<SymbolicExpression.to_dict() of V over its inputs>},
     "actions": [-5, ..., 5], "gamma": 0.99,
     "input_delay": 0,   # optional: samples from a decision to its application
     "reward": {"type": "quadratic_tracking", "output": "alpha", "reference": 0.785..., ...},
     "selection": {"cumulative_reward": ..., "run": r, "iteration": j, ...},
     "provenance": {...}}

V takes the regressor xi_k only. Its variables are the model's regressors, or, where the reward
declares an output periodic (``angles``), the inputs core/value_inputs.py makes of them: the
angle's sin and cos and its wrapped steps. The variable names say which.
Loading parses expressions with the whitelisting parser (never eval) and
refuses anything malformed with an ArtifactError naming the file and field.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from symrl_common.numbers import is_finite_number
from symrl_learning.core.narx import NarxLayout
from symrl_learning.core.policy import GreedyPolicy
from symrl_learning.core.reward import RewardError, parse_reward
from symrl_learning.core.value_inputs import ValueFunction, ValueInputs
from symrl_learning.io.jsonfile import ArtifactError, read_json, write_json_atomic
from symrl_learning.io.model_file import model_from_dict, model_to_dict, read_expression
from symrl_learning.sngp.model import SymbolicExpression
from symrl_plants.specs import spec_of

POLICY_FORMAT = "symrl.policy/1"


@dataclass
class LoadedPolicy:
    path: str
    sha256: str
    plant: str
    ts: float
    layout: NarxLayout
    policy: GreedyPolicy
    value: ValueFunction  # V over the regressor (through its inputs)
    input_limits: tuple[float, float] | None  # the plant's input range, when the file gives it
    doc: dict

    def action(self, xi) -> float:
        """u_k for one regressor vector (DESIGN.md: ``load_policy(path).action(xi)``)."""
        return self.policy.action(xi)


def policy_to_dict(plant, ts, model, value: SymbolicExpression, actions, gamma, reward_spec, selection, provenance,
                   input_delay: int = 0, input_limits=None):
    v = value.to_dict()
    names = list(_value_inputs(v, model.layout, reward_spec.angles).names)
    if v.get("variables") != names:
        raise ValueError(f"V-function variables {v.get('variables')} are not V's inputs {names}")
    doc = {
        "format": POLICY_FORMAT,
        "plant": str(plant),
        "ts": float(ts),
        "model": model_to_dict(model),
        "value": v,
        "actions": [float(a) for a in actions],
        "gamma": float(gamma),
        "input_delay": int(input_delay),
        "reward": reward_spec.to_dict(),
        "selection": selection,
        "provenance": provenance,
    }
    if input_limits is not None:
        doc["input_limits"] = [float(v) for v in input_limits]
    return doc


def save_policy(path, doc: dict) -> None:
    write_json_atomic(path, doc)


def policy_from_dict(doc, path="<dict>", sha256: str = "") -> LoadedPolicy:
    if not isinstance(doc, dict):
        raise ArtifactError(path, "<top>", "must be a JSON object")
    if doc.get("format") != POLICY_FORMAT:
        raise ArtifactError(path, "format", f"expected {POLICY_FORMAT!r}, got {doc.get('format')!r}")
    for key in ("plant", "ts", "model", "value", "actions", "gamma", "reward"):
        if key not in doc:
            raise ArtifactError(path, key, "missing")
    model = model_from_dict(doc["model"], f"{path} (model)")
    layout = model.layout
    try:
        actions = np.array([float(a) for a in doc["actions"]])
    except (TypeError, ValueError, OverflowError):
        raise ArtifactError(path, "actions", f"must be a list of numbers, got {doc['actions']!r}") from None
    if len(actions) < 1 or not np.all(np.isfinite(actions)):
        raise ArtifactError(path, "actions", "must be a non-empty list of finite numbers")
    gamma, ts = doc["gamma"], doc["ts"]
    if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0.0 <= gamma <= 1.0:
        raise ArtifactError(path, "gamma", f"must be a number in [0, 1], got {gamma!r}")
    if not (is_finite_number(ts) and ts > 0):
        raise ArtifactError(path, "ts", f"must be a positive number, got {ts!r}")
    delay = doc.get("input_delay", 0)
    if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
        raise ArtifactError(path, "input_delay", f"must be a whole number >= 0, got {delay!r}")
    limits = doc.get("input_limits")
    if limits is not None:
        ok = (isinstance(limits, list) and len(limits) == 2
              and all(is_finite_number(v) for v in limits)
              and limits[0] < limits[1])
        if not ok:
            raise ArtifactError(path, "input_limits", f"must be [low, high] with low < high, got {limits!r}")
        limits = (float(limits[0]), float(limits[1]))
    try:
        reward = parse_reward(doc["reward"], "reward").bind(layout)
    except RewardError as err:
        raise ArtifactError(path, "reward", str(err)) from None
    inputs = _value_inputs(doc["value"], layout, reward.spec.angles)
    value = ValueFunction(read_expression(doc["value"], path, "value", inputs.names), inputs)
    policy = GreedyPolicy(layout, model, value, actions, reward, float(gamma), delay)
    return LoadedPolicy(str(path), sha256, str(doc["plant"]), float(ts), layout, policy, value, limits, doc)


def _value_inputs(vdoc, layout: NarxLayout, angles) -> ValueInputs:
    """What V sees, by its variable names: the regressors (always read so: files written before angles
    had inputs of their own), or the periodic inputs of the reward's angles."""
    raw = ValueInputs(layout)
    names = vdoc.get("variables") if isinstance(vdoc, dict) else None
    if not angles or names == list(raw.names):
        return raw
    return ValueInputs(layout, angles)


def load_policy(path) -> LoadedPolicy:
    """A policy.json as a LoadedPolicy; ``.action(xi)`` gives u_k."""
    path = Path(path)
    doc = read_json(path)
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    loaded = policy_from_dict(doc, str(path), sha)
    # One decision now: the first call of the compiled evaluator (sngp/program.py)
    # loads it, about 0.3 s, which must not fall on a controller's first step.
    lay = loaded.policy.layout
    loaded.policy.q_values(lay.at_rest(np.zeros(len(lay.outputs))))
    return loaded


def check_policy_fits(loaded: LoadedPolicy, plant: str | None) -> None:
    """Refuse a policy made for another plant, or with actions beyond the plant's input limits."""
    if not plant:
        return
    if loaded.plant != plant:
        raise ArtifactError(loaded.path, "plant", f"the policy is for {loaded.plant!r}, this controls {plant!r}")
    spec = spec_of(plant)
    # The project's plants: their spec's limits; a user's own plant: the ones its learn config gave.
    lo, hi = (spec.u_min, spec.u_max) if spec is not None else (loaded.input_limits or (-math.inf, math.inf))
    bad = [float(a) for a in loaded.policy.actions if not lo <= a <= hi]
    if bad:
        raise ArtifactError(loaded.path, "actions", f"{bad} lie outside the {plant}'s input limits [{lo}, {hi}]")
    if spec is not None and not math.isclose(loaded.ts, spec.ts, rel_tol=1e-9):
        raise ArtifactError(loaded.path, "ts", f"{loaded.ts} s, but the {plant} samples at Ts = {spec.ts} s")
