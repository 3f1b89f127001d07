"""The learner's configuration file (format ``symrl.learn/1``). No ROS.

A config names the plant and, for a plant that is not one of symrl_plants'
(a user's own), its facts: ``ts`` and ``input_limits``; the NARX layout; the
plant's actuation delay (``input_delay``, samples from a decision to its
application; default 0); the SNGP settings of the process model and of value
iteration (with an optional ``value.domain``: the output range whose samples
value iteration uses); the action set; the reward (data); the selection
starts; and the physical check (plants with a simulation model only).
``presets`` hold named overrides (e.g. ``small``) merged over the top level.

Every field is checked here, before any work starts: a missing or malformed
field, or one this format does not have (a typo), is a ConfigError naming the
file and the field. Every preset is checked too, whether it is used or not.

The result is a ``LearnConfig`` of nested frozen records, one per section of
the file: ``model`` (ModelSearch), ``value`` (ValueSearch), ``selection``
(Selection), ``physical_check`` (PhysicalCheck, whose Criterion judges every
closed loop of the config: ``cfg.criterion``) and the row rules of ``model``
and ``value`` (RowRules, ``cfg.rows``). docs/reference/learn-config.md lists
the fields.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from symrl_common.numbers import is_finite_number
from symrl_learning.core.criterion import Criterion
from symrl_learning.core.narx import LayoutError, NarxLayout
from symrl_learning.core.reward import ExpressionReward, QuadraticReward, RewardError, parse_reward
from symrl_learning.core.value_inputs import ValueInputs
from symrl_learning.io.yamlfile import bool_fix, read_yaml
from symrl_learning.learners import BASIS_METHODS
from symrl_learning.learners import METHODS as MODEL_METHODS
from symrl_learning.learners.basis import named_features
from symrl_learning.sngp import resolve_function_set
from symrl_learning.sngp.population import Layout
from symrl_learning.sngp.search import DEFAULT_MAX_CANCELLATION, Search
from symrl_plants.specs import SPECS, spec_of

FORMAT = "symrl.learn/1"
_MISSING = object()


class ConfigError(ValueError):
    pass


def _sngp_params(s, generations: int, epoch_length: int, n_climbs: int, names) -> dict:
    """SNGPRegressor (and Search) parameters of a search section."""
    return dict(population_size=s.population_size, n_generations=generations, epoch_length=epoch_length,
                n_climbs=n_climbs, max_depth=s.max_depth, n_features=s.n_features, function_set=s.functions,
                max_cancellation=s.max_cancellation, variable_names=list(names))


@dataclass(frozen=True)
class SngpSettings:
    """What the ``model`` and the ``value`` sections' SNGP searches share."""

    functions: tuple[str, ...]
    population_size: int
    max_depth: int
    n_features: int
    n_runs: int


@dataclass(frozen=True)
class ModelSearch(SngpSettings):
    """Section ``model``: the process model's learner and its settings, and the clip of its outputs."""

    n_epochs: int = 1  # SNGP: epochs x epoch_length generations
    epoch_length: int = 1000
    method: str = "sngp"  # the learner (learners/__init__.py)
    degree: int = 2  # the library learners' highest monomial degree
    operon_seconds: float = 60.0  # method operon: its time budget per output
    features: tuple[str, ...] = ()  # least_squares, sindy: library terms in the columns' names (learners/basis.py)
    # SNGP's bound on cancelling terms (sngp/search.py): the model's 1e4 by default
    max_cancellation: float | None = DEFAULT_MAX_CANCELLATION
    bounds: dict = field(default_factory=dict)  # output -> (lo or None, hi or None): clipped there (learners/bounded.py)

    def sngp_params(self, names) -> dict:
        """SNGPRegressor parameters: the search climbs twice per epoch (the authors' scheme)."""
        return _sngp_params(self, self.n_epochs * self.epoch_length, self.epoch_length, 2, names)


@dataclass(frozen=True)
class ValueSearch(SngpSettings):
    """Section ``value``: symbolic value iteration's SNGP settings, its V_0 and its discount."""

    generations_per_iteration: int
    n_iterations: int
    gamma: float
    max_cancellation: float | None = None  # none: the paper's value iteration
    # V_0: "zero" (the paper's) or "baseline" (fitted to the plant's baseline controller's returns on the
    # model, in start_generations generations; vi.controller_returns)
    start: str = "zero"
    start_generations: int = 0

    def sngp_params(self, names) -> dict:
        """Search parameters: one climb per iteration's generations."""
        return _sngp_params(self, self.generations_per_iteration, self.generations_per_iteration, 1, names)


@dataclass(frozen=True)
class Selection:
    """Section ``selection``: the starts and horizon every V-function is scored over on the model."""

    initial_outputs: tuple[tuple[float, ...], ...]
    horizon: int  # steps
    # of this many best by reward, select by starts reached on the model (0: off; value_search.check_top)
    check_top: int = 0
    # check_top judges on this many process models: each output's best runs by validation RMSE, the k-th
    # model of the k-th best runs (1: the selected model alone, the paper's); a V must hold on them all
    models: int = 1


@dataclass(frozen=True)
class PhysicalCheck:
    """Section ``physical_check``: the selected policy on the plant's simulation model from these states
    (none: no check), judged by ``criterion``, which also judges ``selection.check_top`` on the model."""

    initial_states: tuple[tuple[float, ...], ...]
    criterion: Criterion


@dataclass(frozen=True)
class RowRules:
    """Which NARX rows the process model and value iteration learn from (``model.domain``,
    ``model.max_step``, ``model.skip_after_reset``, ``value.domain``)."""

    model_domain: dict = field(default_factory=dict)  # output -> (lo, hi): every lag and the target inside
    max_step: dict = field(default_factory=dict)  # output -> bound: rows whose samples change by more per Ts out
    skip_after_reset: int = 0  # the first N rows of every episode are left out of model fitting
    value_domain: dict = field(default_factory=dict)  # output -> (lo, hi): V-iteration rows have every lag inside

    def model_rows(self, layout: NarxLayout, data) -> tuple[np.ndarray, dict[str, int]]:
        """Which rows of ``data`` the process model is fitted and validated on, and how many each rule left
        out: every lag of the output and its target y_{k+1} inside [low, high]; no two consecutive samples
        of the row (its lags and the target) further apart than the bound (a saturated or glitching sensor,
        a velocity limit); not among the first N rows of an episode."""
        keep = np.ones(len(data), dtype=bool)
        dropped = {}

        def apply(label, rule):
            nonlocal keep
            dropped[label] = int(np.count_nonzero(keep & ~rule))
            keep &= rule

        for name, (lo, hi) in self.model_domain.items():
            vals = np.column_stack([_lags(layout, data.X, name), data.Y[:, layout.outputs.index(name)]])
            apply(f"domain {name}", np.all((vals >= lo) & (vals <= hi), axis=1))
        for name, bound in self.max_step.items():
            # y_{k+1}, y_k, ..., newest first
            seq = np.column_stack([data.Y[:, layout.outputs.index(name)], _lags(layout, data.X, name)])
            apply(f"max_step {name}", np.all(np.abs(np.diff(seq, axis=1)) <= bound, axis=1))
        if self.skip_after_reset:
            apply("skip_after_reset", data.k - layout.first_row >= self.skip_after_reset)
        return keep, dropped

    def value_rows(self, layout: NarxLayout, xi: np.ndarray) -> np.ndarray:
        """Which regressors enter value iteration: all lags of each bounded output inside its domain."""
        keep = np.ones(len(xi), dtype=bool)
        for name, (lo, hi) in self.value_domain.items():
            lags = _lags(layout, xi, name)
            keep &= np.all((lags >= lo) & (lags <= hi), axis=1)
        return keep


def _lags(layout: NarxLayout, rows: np.ndarray, name: str) -> np.ndarray:
    """The columns of an output's lags in regressor rows, newest first."""
    c = layout.outputs.index(name) * layout.ny
    return rows[:, c : c + layout.ny]


@dataclass(frozen=True)
class LearnConfig:
    source: str
    name: str
    plant: str
    ts: float  # sampling period of the plant, s
    input_limits: tuple[float, float]
    topic: str
    layout: NarxLayout
    input_delay: int  # samples from a decision to its application on the plant
    min_rows: int
    train_fraction: float
    split_seed: int
    subsample: int | None
    seed: int
    model: ModelSearch
    value: ValueSearch
    actions: tuple[float, ...]
    reward: QuadraticReward | ExpressionReward
    selection: Selection
    check: PhysicalCheck
    rows: RowRules
    angles: tuple[str, ...]  # periodic outputs (period 2 pi): rewards and evaluation wrap their errors
    preset: str | None
    # layout lags to choose from the data ((ny options), (nu options)); None: the layout as written
    lag_search: tuple | None = None

    @property
    def criterion(self) -> Criterion:
        """The physical check's criterion: wherever a closed loop of this config is judged."""
        return self.check.criterion


class _Section:
    """One mapping of the document: typed reads, and a refusal of the keys nobody read."""

    def __init__(self, doc, where: str):
        if not isinstance(doc, dict):
            raise ConfigError(f"{where}: must be a mapping, got {doc!r}")
        self.doc, self.where, self.read = doc, where, set()

    def raw(self, key, default=_MISSING):
        self.read.add(key)
        if key in self.doc:
            return self.doc[key]
        if default is _MISSING:
            raise ConfigError(f"{self.where}: missing field {key!r}")
        return default

    def section(self, key, default=_MISSING) -> "_Section":
        value = self.raw(key, default)
        return _Section({} if value is None else value, f"{self.where}.{key}")

    def bool(self, key, default=_MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise ConfigError(f"{self.where}.{key}: must be true or false, got {value!r}; {bool_fix(value)}")
        return value

    def int(self, key, minimum=1, default=_MISSING) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise ConfigError(f"{self.where}.{key}: must be an integer >= {minimum}, got {value!r}")
        return value

    def float(self, key, lo=-math.inf, hi=math.inf, default=_MISSING, open_lo=False) -> float:
        value = self.raw(key, default)
        if isinstance(value, bool):
            raise ConfigError(f"{self.where}.{key}: must be a number, got {value!r}")
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"{self.where}.{key}: must be a number, got {value!r}") from None
        low_ok = value > lo if open_lo else value >= lo
        if not (math.isfinite(value) and low_ok and value <= hi):
            bracket = "(" if open_lo else "["
            raise ConfigError(f"{self.where}.{key}: must be a finite number in {bracket}{lo}, {hi}], got {value!r}")
        return value

    def vectors(self, key, length, default=_MISSING) -> tuple[tuple[float, ...], ...]:
        value = self.raw(key, default)
        where = f"{self.where}.{key}"
        try:
            out = tuple(tuple(float(v) for v in row) for row in value)
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: must be a list of number lists, got {value!r}") from None
        for i, row in enumerate(out):
            if len(row) != length or not all(math.isfinite(v) for v in row):
                raise ConfigError(f"{where}[{i}]: must be {length} finite numbers, got {list(row)}")
        return out

    def done(self) -> None:
        unknown = sorted(set(self.doc) - self.read, key=str)
        if unknown:
            raise ConfigError(f"{self.where}: unknown field {unknown[0]!r} (this section has "
                              f"{sorted(self.read)})")


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def _features(sec: _Section, method: str, columns) -> tuple[str, ...]:
    """model.features: extra library terms of the basis learners, each checked against the layout's columns."""
    texts = sec.raw("features", [])
    where = f"{sec.where}.features"
    if not isinstance(texts, list) or not all(isinstance(t, str) for t in texts):
        raise ConfigError(f"{where}: must be a list of expressions, got {texts!r}")
    if texts and method not in BASIS_METHODS:
        raise ConfigError(f"{where}: only the library learners {sorted(BASIS_METHODS)} take extra terms; "
                          f"model.method is {method!r}")
    for i, text in enumerate(texts):
        try:
            named_features([text], columns)
        except ValueError as err:
            raise ConfigError(f"{where}[{i}]: {err}") from None
    return tuple(texts)


def _max_cancellation(sec: _Section, value_iteration: bool) -> float | None:
    """The section's bound on cancelling terms; null: none. Absent: the process model's default bound
    (an ill-conditioned model amplifies its regressors' errors in the closed loop), none for the
    V-functions (the paper's value iteration)."""
    value = sec.raw("max_cancellation", None if value_iteration else DEFAULT_MAX_CANCELLATION)
    return None if value is None else sec.float("max_cancellation", 1.0, math.inf, open_lo=True,
                                                default=value)


def _functions(sec: _Section) -> tuple[str, ...]:
    funcs = sec.raw("functions")
    if not isinstance(funcs, list) or not funcs or not all(isinstance(f, str) for f in funcs):
        raise ConfigError(f"{sec.where}.functions: must be a list of function names, got {funcs!r}")
    try:
        resolve_function_set(funcs)
    except ValueError as err:
        raise ConfigError(f"{sec.where}.functions: {err}") from None
    return tuple(funcs)


def _sngp_common(sec: _Section, value_iteration: bool) -> dict:
    """The SNGP fields the model and the value sections share."""
    return dict(functions=_functions(sec), population_size=sec.int("population_size", 10),
                max_depth=sec.int("max_depth", 1), n_features=sec.int("n_features", 1), n_runs=sec.int("n_runs", 1),
                max_cancellation=_max_cancellation(sec, value_iteration))


def _value_search(sec: _Section) -> ValueSearch:
    start = sec.raw("start", "zero")
    if start not in VALUE_STARTS:
        raise ConfigError(f"{sec.where}.start: must be one of {list(VALUE_STARTS)}, got {start!r}")
    baseline = start == "baseline"
    if not baseline and sec.raw("start_generations", None) is not None:
        raise ConfigError(f"{sec.where}.start_generations: only with {sec.where}.start baseline")
    return ValueSearch(**_sngp_common(sec, True), generations_per_iteration=sec.int("generations_per_iteration", 1),
                       # from a baseline's value, V_0 is a candidate itself: no iteration is needed
                       n_iterations=(sec.int("n_iterations", 0, default=0) if baseline
                                     else sec.int("n_iterations", 1)),
                       gamma=sec.float("gamma", 0.0, 1.0), start=start,
                       start_generations=sec.int("start_generations", 1, default=2000) if baseline else 0)


def _model_search(sec: _Section, layout: NarxLayout) -> ModelSearch:
    method = sec.raw("method", "sngp")
    if method not in MODEL_METHODS:
        raise ConfigError(f"{sec.where}.method: must be one of {list(MODEL_METHODS)}, got {method!r}")
    return ModelSearch(**_sngp_common(sec, False), n_epochs=sec.int("n_epochs", 1),
                       epoch_length=sec.int("epoch_length", 1), method=method,
                       degree=sec.int("degree", 1, default=2), features=_features(sec, method, layout.columns),
                       operon_seconds=sec.float("operon_seconds", 0.0, 86400.0, default=60.0, open_lo=True),
                       bounds=_output_bounds(sec.section("bounds", {}), layout))


VALUE_STARTS = ("zero", "baseline")
MAX_LAG = 10


def _lag_search(doc, where: str):
    """(the layout document with ``auto`` lags set to max_lag, ((ny options), (nu options)) or None)."""
    if not isinstance(doc, dict) or not ("auto" in (doc.get("ny"), doc.get("nu")) or "max_lag" in doc):
        return doc, None
    doc = dict(doc)
    max_lag = doc.pop("max_lag", 4)
    if isinstance(max_lag, bool) or not isinstance(max_lag, int) or not 1 <= max_lag <= MAX_LAG:
        raise ConfigError(f"{where}.max_lag: must be an integer in 1..{MAX_LAG}, got {max_lag!r}")
    if "auto" not in (doc.get("ny"), doc.get("nu")):
        raise ConfigError(f"{where}.max_lag: only with ny: auto or nu: auto")
    options = {}
    for key in ("ny", "nu"):
        if doc.get(key) == "auto":
            options[key] = tuple(range(1, max_lag + 1))
            doc[key] = max_lag  # a placeholder until learn has chosen (pipeline/lags.py)
        else:
            options[key] = (doc.get(key),)
    return doc, (options["ny"], options["nu"])


def _output_names(sec: _Section, layout: NarxLayout) -> list[str]:
    """The keys of a per-output section (model.domain, ...), each checked to be an output."""
    for name in sec.doc:
        if name not in layout.outputs:
            raise ConfigError(f"{sec.where}: {name!r} is not an output {list(layout.outputs)}")
    return list(sec.doc)


def _domain(sec: _Section, layout: NarxLayout) -> dict:
    out = {}
    for name in _output_names(sec, layout):
        bounds = sec.raw(name)
        try:
            lo, hi = (float(b) for b in bounds)
        except (TypeError, ValueError):
            raise ConfigError(f"{sec.where}.{name}: must be [low, high], got {bounds!r}") from None
        if not lo < hi:
            raise ConfigError(f"{sec.where}.{name}: low must be below high, got [{lo}, {hi}]")
        out[name] = (lo, hi)
    return out


def _bounds(sec: _Section, layout: NarxLayout) -> dict:
    out = {}
    for name in _output_names(sec, layout):
        out[name] = sec.float(name, 0.0, math.inf, open_lo=True)
    return out


def _output_bounds(sec: _Section, layout: NarxLayout) -> dict:
    """model.bounds: {output: [low, high]}, either side null (none), e.g. {y2: [0.0, null]} for a floor."""
    out = {}
    for name in _output_names(sec, layout):
        value = sec.raw(name)
        where = f"{sec.where}.{name}"
        if not isinstance(value, list) or len(value) != 2 or all(v is None for v in value):
            raise ConfigError(f"{where}: must be [low, high] with null for no bound on a side, got {value!r}")
        lo, hi = (None if v is None else _finite(v, where) for v in value)
        if lo is not None and hi is not None and not lo < hi:
            raise ConfigError(f"{where}: low must be below high, got [{lo}, {hi}]")
        out[name] = (lo, hi)
    return out


def _finite(value, where: str) -> float:
    if not is_finite_number(value):
        raise ConfigError(f"{where}: bounds must be finite numbers or null, got {value!r}")
    return float(value)


def _plant_facts(top: _Section, plant: str):
    """Ts and input limits: the plant spec's for the project's plants, the config's for any other."""
    spec = spec_of(plant)
    if spec is None:
        what = f"plant {plant!r} is not one of symrl_plants' {sorted(SPECS)}, so the config must say"
        if "ts" not in top.doc:
            raise ConfigError(f"{top.where}.ts: missing; {what} its sampling period in seconds")
        if "input_limits" not in top.doc:
            raise ConfigError(f"{top.where}.input_limits: missing; {what} its input range [low, high]")
    ts = top.float("ts", 0.0, 3600.0, default=spec.ts if spec else _MISSING, open_lo=True)
    limits = top.raw("input_limits", default=[spec.u_min, spec.u_max] if spec else _MISSING)
    try:
        lo, hi = (float(v) for v in limits)
    except (TypeError, ValueError):
        raise ConfigError(f"{top.where}.input_limits: must be [low, high], got {limits!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ConfigError(f"{top.where}.input_limits: must be finite with low < high, got {limits!r}")
    if spec is not None and (ts != spec.ts or (lo, hi) != (spec.u_min, spec.u_max)):
        raise ConfigError(f"{top.where}: the {plant} samples at Ts = {spec.ts} s with inputs in "
                          f"[{spec.u_min}, {spec.u_max}] (symrl_plants.specs); the config says ts {ts}, "
                          f"input_limits [{lo}, {hi}]. Leave them out, or name your own plant.")
    return spec, ts, (lo, hi)


def _layout(top: _Section, spec, plant: str):
    """(the layout, its lag search or None, the periodic outputs)."""
    source = top.where
    layout_doc, lag_search = _lag_search(top.raw("layout"), f"{source}.layout")
    try:
        layout = NarxLayout.from_dict(layout_doc)
    except LayoutError as err:
        raise ConfigError(f"{source}.{err}") from None
    angles = top.raw("angles", [])
    if not isinstance(angles, list) or not all(a in layout.outputs for a in angles):
        raise ConfigError(f"{source}.angles: must list outputs of the layout {list(layout.outputs)}, got {angles!r}")
    if spec is not None and not set(angles) <= set(spec.angles):
        raise ConfigError(f"{source}.angles: {sorted(set(angles) - set(spec.angles))} are not angles of the "
                          f"{plant} (symrl_plants.specs: {list(spec.angles)})")
    return layout, lag_search, tuple(angles)


def _reward(top: _Section, layout: NarxLayout, angles: tuple[str, ...]) -> QuadraticReward | ExpressionReward:
    source = top.where
    try:
        reward = parse_reward(top.raw("reward"), f"{source}.reward")
        if reward.angles and tuple(reward.angles) != angles:
            raise RewardError(f"{source}.reward.angles: declare periodic outputs once, in {source}.angles")
        if angles:
            reward = reward.with_angles(angles)
        reward.bind(layout, f"{source}.reward")
    except RewardError as err:
        raise ConfigError(str(err)) from None
    return reward


def _actions(top: _Section, limits) -> tuple[float, ...]:
    source = top.where
    actions = top.raw("actions")
    try:
        actions = tuple(float(a) for a in actions)
    except (TypeError, ValueError):
        raise ConfigError(f"{source}.actions: must be a list of numbers, got {actions!r}") from None
    if len(actions) < 2 or len(set(actions)) != len(actions) or list(actions) != sorted(actions):
        raise ConfigError(f"{source}.actions: need at least 2 distinct actions in increasing order")
    outside = [a for a in actions if not limits[0] <= a <= limits[1]]
    if outside:
        raise ConfigError(f"{source}.actions: {outside} lie outside the input limits [{limits[0]}, {limits[1]}]")
    return actions


def _selection(sec: _Section, layout: NarxLayout) -> Selection:
    out = Selection(initial_outputs=sec.vectors("initial_outputs", len(layout.outputs)),
                    horizon=sec.int("horizon", 1), check_top=sec.int("check_top", 0, default=0),
                    models=sec.int("models", 1, default=1))
    if not out.initial_outputs:
        raise ConfigError(f"{sec.where}.initial_outputs: needs at least one start")
    if out.models > 1 and not out.check_top:
        raise ConfigError(f"{sec.where}.models: {out.models} models judge selection.check_top; set check_top too")
    return out


def _check_models(where: str, selection: Selection, model: ModelSearch) -> None:
    """selection.models needs as many runs of the process model (model.method sngp: one fit otherwise)."""
    runs = model.n_runs if model.method == "sngp" else 1
    if selection.models > runs:
        raise ConfigError(f"{where}.models: {selection.models} process models to judge on, but model.method "
                          f"{model.method} gives {runs} (model.n_runs {model.n_runs})")


def _physical_check(sec: _Section, spec, plant: str, input_delay: int, layout: NarxLayout) -> PhysicalCheck:
    """The section's starts (only for a plant with a simulation model) and its criterion, which also judges
    ``selection.check_top`` on the model: so a plant of one's own may give the criterion without starts
    (defaults without the section)."""
    simulated = spec is not None and spec.model is not None
    if "initial_states" in sec.doc and not simulated:
        raise ConfigError(f"{sec.where}.initial_states: the plant {plant!r} has no simulation model in "
                          "symrl_plants, so there is nothing to check on; leave initial_states out (the "
                          "criterion's fields still judge selection.check_top on the model)")
    states = sec.vectors("initial_states", len(spec.simulator().state_names), default=()) if simulated else ()
    keep = _domain(sec.section("keep_within", {}), layout)
    criterion = Criterion(duration_s=sec.float("duration_s", 0.0, 3600.0, default=5.0, open_lo=True),
                          tolerance=sec.float("tolerance", 0.0, math.inf, default=0.1, open_lo=True),
                          reach_within_s=sec.float("reach_within_s", 0.0, 3600.0, default=5.0, open_lo=True),
                          start_at_rest=sec.bool("start_at_rest", default=False), input_delay=input_delay,
                          keep_within=tuple((name, lo, hi) for name, (lo, hi) in keep.items()))
    if spec is not None:
        criterion = criterion.with_limits(spec.output_limits)
    return PhysicalCheck(states, criterion)


def _check_population(where: str, settings: SngpSettings, n_vars: int) -> None:
    """The population must hold the search's inputs and its fixed nodes (sngp/population.py): checked here,
    before any work starts, not in the first run."""
    d = Search()
    try:
        Layout.for_size(settings.population_size, n_vars, d.n_head, d.n_constants, d.n_transformed)
    except ValueError as err:
        least = n_vars + d.n_head + d.n_constants + d.n_transformed
        raise ConfigError(f"{where}.population_size: {err}; with these {n_vars} inputs it must be at least "
                          f"{least}") from None


def _rows(model: _Section, value: _Section, layout: NarxLayout) -> RowRules:
    return RowRules(model_domain=_domain(model.section("domain", {}), layout),
                    max_step=_bounds(model.section("max_step", {}), layout),
                    skip_after_reset=model.int("skip_after_reset", 0, default=0),
                    value_domain=_domain(value.section("domain", {}), layout))


def _parse(doc: dict, source: str, preset: str | None) -> LearnConfig:
    top = _Section(doc, source)
    if top.raw("format", None) != FORMAT:
        raise ConfigError(f"{source}: field 'format' must be {FORMAT!r}, got {doc.get('format')!r}")
    top.raw("presets", None)  # checked by parse_config
    plant = str(top.raw("plant"))
    spec, ts, limits = _plant_facts(top, plant)
    layout, lag_search, angles = _layout(top, spec, plant)
    reward = _reward(top, layout, angles)
    actions = _actions(top, limits)
    split, sel, model, value = (top.section(k, d) for k, d in
                                (("split", {}), ("selection", _MISSING), ("model", _MISSING), ("value", _MISSING)))
    value_settings = _value_search(value)
    if value_settings.start == "baseline" and (spec is None or spec.baseline is None):
        raise ConfigError(f"{source}.value.start: baseline needs a plant with a baseline controller "
                          f"(symrl_plants.specs: baseline); the {plant} has none")
    check = top.section("physical_check", {})
    subsample = top.raw("subsample", None)
    input_delay = top.int("input_delay", 0, default=0)
    cfg = LearnConfig(
        source=source, name=str(top.raw("name")), plant=plant, ts=ts, input_limits=limits,
        topic=str(top.raw("topic", "/measurement")), layout=layout, input_delay=input_delay,
        min_rows=top.int("min_rows", 1, default=100),
        train_fraction=split.float("train_fraction", 0.05, 0.95, default=2 / 3),
        split_seed=split.int("seed", 0, default=0),
        subsample=None if subsample is None else top.int("subsample", 10),
        seed=top.int("seed", 0, default=0),
        model=_model_search(model, layout), value=value_settings, actions=actions, reward=reward,
        selection=_selection(sel, layout), check=_physical_check(check, spec, plant, input_delay, layout),
        rows=_rows(model, value, layout), angles=angles, preset=preset, lag_search=lag_search,
    )
    for sec in (top, split, sel, model, value, check):
        sec.done()
    _check_models(sel.where, cfg.selection, cfg.model)
    if cfg.model.method == "sngp":
        _check_population(model.where, cfg.model, len(layout.columns))
    _check_population(value.where, cfg.value, len(ValueInputs(layout, angles).names))
    return cfg


def parse_config(doc, source: str, preset: str | None = None) -> LearnConfig:
    """A LearnConfig from a loaded YAML document, with ``preset`` merged; every preset is checked."""
    if not isinstance(doc, dict):
        raise ConfigError(f"{source}: expected a mapping at the top level")
    presets = doc.get("presets") or {}
    if not isinstance(presets, dict):
        raise ConfigError(f"{source}.presets: must map preset names to overrides, got {presets!r}")
    if preset is not None and preset not in presets:
        raise ConfigError(f"{source}: no preset {preset!r}; it has {sorted(presets)}")
    for name, over in presets.items():
        if not isinstance(over, dict):
            raise ConfigError(f"{source}.presets.{name}: must be a mapping of overrides, got {over!r}")
    # The top level first (its errors name no preset), then the one asked for, then the others.
    base = _parse(doc, source, None)
    cfg = base if preset is None else _parse(_merge(doc, presets[preset]), f"{source} (preset {preset})", preset)
    for name, over in presets.items():
        if name != preset:
            _parse(_merge(doc, over), f"{source} (preset {name})", name)
    return cfg


def load_config(path: str | Path, preset: str | None = None) -> LearnConfig:
    return parse_config(read_yaml(path, ConfigError, "config"), str(path), preset)
