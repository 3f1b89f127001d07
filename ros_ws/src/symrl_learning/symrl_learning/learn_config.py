"""The learner's configuration file (format symrl.learn/1). No ROS.

A config names the NARX layout, the plant's actuation delay (``input_delay``,
samples from a decision to its application; default 0), the SNGP settings of the process model and of
value iteration (with an optional ``value.domain``: the output range whose
samples value iteration uses), the action set, the reward (data), the selection starts and
the physical check; ``presets`` hold named overrides (e.g. ``small``) merged
over the top level. Every field is checked here, so a bad config is refused
before any work starts, with the file and the field in the message.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from symrl_learning.narx import NarxError, NarxLayout
from symrl_learning.reward import QuadraticTracking, RewardError, parse_reward

FORMAT = "symrl.learn/1"


class ConfigError(ValueError):
    pass


@dataclass(frozen=True)
class SearchSettings:
    functions: tuple[str, ...]
    population_size: int
    max_depth: int
    n_features: int
    n_runs: int
    n_epochs: int = 1  # process model: epochs x epoch_length generations
    epoch_length: int = 1000
    generations_per_iteration: int = 0  # value iteration only
    n_iterations: int = 0
    gamma: float = 0.0


@dataclass(frozen=True)
class LearnConfig:
    source: str
    name: str
    plant: str
    topic: str
    layout: NarxLayout
    input_delay: int  # samples from a decision to its application on the plant
    min_rows: int
    train_fraction: float
    split_seed: int
    subsample: int | None
    seed: int
    model: SearchSettings
    value: SearchSettings
    actions: tuple[float, ...]
    reward: QuadraticTracking
    selection_outputs: tuple[tuple[float, ...], ...]
    selection_horizon: int
    check_states: tuple[tuple[float, ...], ...]
    check_duration_s: float
    check_tolerance: float
    value_domain: dict  # output -> (lo, hi): V-iteration rows have every lag of it inside
    preset: str | None
    raw: dict  # the merged document, for provenance


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def _get(doc: dict, key: str, where: str):
    if not isinstance(doc, dict) or key not in doc:
        raise ConfigError(f"{where}: missing field {key!r}")
    return doc[key]


def _int(doc, key, where, minimum=1, default=None):
    value = doc.get(key, default) if default is not None else _get(doc, key, where)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f"{where}.{key}: must be an integer >= {minimum}, got {value!r}")
    return value


def _float(doc, key, where, lo=-math.inf, hi=math.inf, default=None):
    value = doc.get(key, default) if default is not None else _get(doc, key, where)
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}.{key}: must be a number, got {value!r}") from None
    if not (lo <= value <= hi) or not math.isfinite(value):
        raise ConfigError(f"{where}.{key}: must be in [{lo}, {hi}], got {value!r}")
    return value


def _vectors(value, where, length) -> tuple[tuple[float, ...], ...]:
    try:
        out = tuple(tuple(float(v) for v in row) for row in value)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: must be a list of number lists, got {value!r}") from None
    if not out or any(len(row) != length for row in out):
        raise ConfigError(f"{where}: every entry must have {length} numbers")
    return out


def _search(doc: dict, where: str, value_iteration: bool) -> SearchSettings:
    funcs = _get(doc, "functions", where)
    if not isinstance(funcs, list) or not funcs or not all(isinstance(f, str) for f in funcs):
        raise ConfigError(f"{where}.functions: must be a list of function names, got {funcs!r}")
    common = dict(
        functions=tuple(funcs),
        population_size=_int(doc, "population_size", where, 10),
        max_depth=_int(doc, "max_depth", where, 1),
        n_features=_int(doc, "n_features", where, 1),
        n_runs=_int(doc, "n_runs", where, 1),
    )
    if value_iteration:
        return SearchSettings(
            **common,
            generations_per_iteration=_int(doc, "generations_per_iteration", where, 1),
            n_iterations=_int(doc, "n_iterations", where, 1),
            gamma=_float(doc, "gamma", where, 0.0, 1.0),
        )
    return SearchSettings(
        **common, n_epochs=_int(doc, "n_epochs", where, 1), epoch_length=_int(doc, "epoch_length", where, 1)
    )


def _domain(doc, layout: NarxLayout, where: str) -> dict:
    if not isinstance(doc, dict):
        raise ConfigError(f"{where}: must map output names to [low, high], got {doc!r}")
    out = {}
    for name, bounds in doc.items():
        if name not in layout.outputs:
            raise ConfigError(f"{where}: {name!r} is not an output {list(layout.outputs)}")
        try:
            lo, hi = (float(b) for b in bounds)
        except (TypeError, ValueError):
            raise ConfigError(f"{where}.{name}: must be [low, high], got {bounds!r}") from None
        if not lo < hi:
            raise ConfigError(f"{where}.{name}: low must be below high, got [{lo}, {hi}]")
        out[name] = (lo, hi)
    return out


def value_rows(cfg: "LearnConfig", xi) -> "np.ndarray":
    """Which regressors enter value iteration: all lags of each bounded output inside its domain."""
    import numpy as np

    keep = np.ones(len(xi), dtype=bool)
    lay = cfg.layout
    for name, (lo, hi) in cfg.value_domain.items():
        c = lay.outputs.index(name) * lay.ny
        lags = xi[:, c : c + lay.ny]
        keep &= np.all((lags >= lo) & (lags <= hi), axis=1)
    return keep


def parse_config(doc: dict, source: str, preset: str | None = None) -> LearnConfig:
    if not isinstance(doc, dict):
        raise ConfigError(f"{source}: expected a mapping at the top level")
    if doc.get("format") != FORMAT:
        raise ConfigError(f"{source}: field 'format' must be {FORMAT!r}, got {doc.get('format')!r}")
    presets = doc.get("presets", {}) or {}
    if preset is not None:
        if preset not in presets:
            raise ConfigError(f"{source}: no preset {preset!r}; it has {sorted(presets)}")
        doc = _merge(doc, presets[preset])
    try:
        layout = NarxLayout.from_dict(_get(doc, "layout", source), f"{source}.layout")
        reward = parse_reward(_get(doc, "reward", source), f"{source}.reward")
        reward.bind(layout)
    except (NarxError, RewardError) as err:
        raise ConfigError(str(err)) from None
    actions = _get(doc, "actions", source)
    try:
        actions = tuple(float(a) for a in actions)
    except (TypeError, ValueError):
        raise ConfigError(f"{source}.actions: must be a list of numbers, got {actions!r}") from None
    if len(actions) < 2 or len(set(actions)) != len(actions) or list(actions) != sorted(actions):
        raise ConfigError(f"{source}.actions: need at least 2 distinct actions in increasing order")
    split = doc.get("split", {}) or {}
    sel = _get(doc, "selection", source)
    check = doc.get("physical_check") or {}
    domain = _domain(_get(doc, "value", source).get("domain") or {}, layout, f"{source}.value.domain")
    subsample = doc.get("subsample")
    if subsample is not None:
        subsample = _int(doc, "subsample", source, 10)
    return LearnConfig(
        source=source,
        name=str(_get(doc, "name", source)),
        plant=str(_get(doc, "plant", source)),
        topic=str(doc.get("topic", "/measurement")),
        layout=layout,
        input_delay=_int(doc, "input_delay", source, 0, default=0),
        min_rows=_int(doc, "min_rows", source, 1, default=100),
        train_fraction=_float(split, "train_fraction", f"{source}.split", 0.05, 0.95, default=2 / 3),
        split_seed=_int(split, "seed", f"{source}.split", 0, default=0) if "seed" in split else 0,
        subsample=subsample,
        seed=_int(doc, "seed", source, 0, default=0) if "seed" in doc else 0,
        model=_search(_get(doc, "model", source), f"{source}.model", False),
        value=_search(_get(doc, "value", source), f"{source}.value", True),
        actions=actions,
        reward=reward,
        selection_outputs=_vectors(_get(sel, "initial_outputs", f"{source}.selection"),
                                   f"{source}.selection.initial_outputs", len(layout.outputs)),
        selection_horizon=_int(sel, "horizon", f"{source}.selection", 1),
        check_states=tuple(tuple(float(v) for v in s) for s in check.get("initial_states", [])),
        check_duration_s=float(check.get("duration_s", 5.0)),
        check_tolerance=float(check.get("tolerance", 0.1)),
        value_domain=domain,
        preset=preset,
        raw=doc,
    )


def load_config(path: str | Path, preset: str | None = None) -> LearnConfig:
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise ConfigError(f"{path}: cannot read config: {err.strerror}") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML: {err}") from None
    return parse_config(doc, str(path), preset)
