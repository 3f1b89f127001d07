"""Data-collection protocols (section III of the paper) as data, no ROS.

A protocol YAML (format ``symrl.protocol/1``) lists segments; each segment
expands into episodes, each episode is an optional reset state, a number of
steps, and an input rule. Segment types:

  random_every_step  steps N; a new random value from ``values`` every step
  random_held        steps N, hold H; a new random value every H steps
                     (either: one episode, or with ``initial_states`` one of N steps from each)
  free_runs          steps N (or duration_s) per run, constant ``u``, one run
                     from each of ``initial_states``
  heuristic          steps N; a named feedback rule on the measured outputs

A random or heuristic segment may add ``centre: {output: x, gain: 8, damping: 4}``: feedback
u += -gain (y_k - position) - damping (y_k - y_{k-1}) / Ts on one output (``position`` default 0), the
sum clipped to the range of ``values``. It keeps an output that the random inputs would walk away (a
cart on a finite track) near its position, while the rest of the plant is still excited.

``values`` defaults to the protocol's ``actions``, which default to the
plant's action set (symrl_plants.specs); Ts is the plant's too. A plant that is
not one of symrl_plants' gives ``actions`` (and ``ts``, for ``duration_s``).
``reset`` per segment: a state,
``default`` (the plant's default state; the default), or ``none`` (keep going
without a reset, for hardware that cannot be teleported). All random draws come
from one generator seeded by ``seed``, drawn when the protocol is expanded, so
the inputs do not depend on timing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from symrl_learning.io.yamlfile import read_yaml
from symrl_plants.heuristics import HEURISTICS
from symrl_plants.specs import spec_of

FORMAT = "symrl.protocol/1"


class ExcitationProtocolError(ValueError):
    """A protocol file that cannot be run; the message names file and field."""


@dataclass(frozen=True)
class Centring:
    """A segment's ``centre``: PD feedback on one output added to the inputs, clipped to [low, high]."""

    output: str
    gain: float
    damping: float
    ts: float
    low: float
    high: float
    position: float = 0.0

    def __call__(self, u: float, y_k: float, y_km1: float) -> float:
        u = u - self.gain * (y_k - self.position) - self.damping * (y_k - y_km1) / self.ts
        return float(min(max(u, self.low), self.high))


@dataclass(frozen=True)
class PlannedEpisode:
    """One reset-to-end stretch of a protocol."""

    kind: str  # the segment type
    reset: tuple[float, ...] | str | None  # a state, "default", or None: no reset
    steps: int
    inputs: tuple[float, ...] | None  # pre-drawn u_0..u_{N-1}, or None for a heuristic
    heuristic: str | None = None
    centre: Centring | None = None

    def input_for(self, k: int, names: Sequence[str], history: Sequence[np.ndarray]) -> float:
        """u_k, given the outputs y_0..y_k measured in this episode."""
        if self.inputs is not None:
            u = self.inputs[k]
        else:
            rule = HEURISTICS[self.heuristic]
            u = rule(*self._last_two(rule.output, names, history))
        return u if self.centre is None else self.centre(u, *self._last_two(self.centre.output, names, history))

    @staticmethod
    def _last_two(output: str, names: Sequence[str], history: Sequence[np.ndarray]):
        """y_k and y_{k-1} of one output (y_{k-1} = y_k on the first sample)."""
        if output not in names:
            raise ExcitationProtocolError(f"the protocol acts on output {output!r}, but the plant measures "
                                          f"{list(names)}")
        i = list(names).index(output)
        y_k = history[-1][i]
        return y_k, history[-2][i] if len(history) > 1 else y_k


@dataclass(frozen=True)
class Protocol:
    name: str
    plant: str
    seed: int
    actions: tuple[float, ...]
    episodes: tuple[PlannedEpisode, ...]

    @property
    def total_steps(self) -> int:
        return sum(e.steps for e in self.episodes)

    def action_index(self, u: float) -> int:
        """Index of u in the action set, or -1 when u is not one of them."""
        for i, a in enumerate(self.actions):
            if a == u:
                return i
        return -1


def _need(seg: dict, key: str, where: str):
    if key not in seg:
        raise ExcitationProtocolError(f"{where}: missing field {key!r}")
    return seg[key]


def _positive_int(value, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ExcitationProtocolError(f"{where}: must be a positive integer, got {value!r}")
    return value


def _float(value, where: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ExcitationProtocolError(f"{where}: must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise ExcitationProtocolError(f"{where}: must be a finite number, got {value!r}")
    return out


def _positive_float(value, where: str) -> float:
    out = _float(value, where)
    if out <= 0:
        raise ExcitationProtocolError(f"{where}: must be a positive number, got {value!r}")
    return out


def _floats(value, where: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)):  # a string or a mapping would be read item by item
        raise ExcitationProtocolError(f"{where}: must be a list of numbers, got {value!r}")
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ExcitationProtocolError(f"{where}: must be a list of numbers, got {value!r}") from None
    if not out or not all(math.isfinite(v) for v in out):
        raise ExcitationProtocolError(f"{where}: must be a non-empty list of finite numbers, got {value!r}")
    return out


def _parse_reset(seg: dict, where: str):
    reset = seg.get("reset", "default")
    if reset in ("default", "none", None):
        return None if reset in ("none", None) else "default"
    return _floats(reset, f"{where}.reset")


def _resets(seg: dict, where: str) -> list:
    """A random segment's resets: one episode from ``reset`` (the default), or one from each of its
    ``initial_states`` (a list of states; not both)."""
    if "initial_states" not in seg:
        return [_parse_reset(seg, where)]
    if "reset" in seg:
        raise ExcitationProtocolError(f"{where}: give reset or initial_states, not both")
    states = seg["initial_states"]
    if not isinstance(states, list) or not states:
        raise ExcitationProtocolError(f"{where}.initial_states: must be a non-empty list of states")
    return [_floats(x, f"{where}.initial_states[{j}]") for j, x in enumerate(states)]


def _steps_of(seg: dict, where: str, ts: float | None) -> int:
    if "duration_s" in seg:
        if ts is None:
            raise ExcitationProtocolError(f"{where}: duration_s needs the plant's Ts (field 'ts')")
        duration = _positive_float(seg["duration_s"], f"{where}.duration_s")
        return _positive_int(int(round(duration / ts)), f"{where}.duration_s")
    return _positive_int(_need(seg, "steps", where), f"{where}.steps")


_CENTRE_FIELDS = {"output", "gain", "damping", "position"}


def _centre(seg: dict, where: str, values, ts) -> Centring | None:
    doc = seg.get("centre")
    if doc is None:
        return None
    where = f"{where}.centre"
    if not isinstance(doc, dict) or not isinstance(doc.get("output"), str):
        raise ExcitationProtocolError(f"{where}: must be a mapping with 'output' (a name), 'gain', 'damping'")
    unknown = sorted(set(doc) - _CENTRE_FIELDS)
    if unknown:
        raise ExcitationProtocolError(f"{where}: unknown field(s) {unknown}; known: {sorted(_CENTRE_FIELDS)}")
    if ts is None:
        raise ExcitationProtocolError(f"{where}: needs the plant's Ts (field 'ts')")
    gain, damping = (_float(doc.get(k, 0.0), f"{where}.{k}") for k in ("gain", "damping"))
    if gain < 0 or damping < 0:
        raise ExcitationProtocolError(f"{where}: gain and damping must be >= 0, got {gain}, {damping}")
    return Centring(doc["output"], gain, damping, ts, min(values), max(values),
                    _float(doc.get("position", 0.0), f"{where}.position"))


def _expand(seg: dict, where: str, rng, actions, ts) -> list[PlannedEpisode]:
    kind = _need(seg, "type", where)
    values = _floats(seg.get("values", actions), f"{where}.values")
    centre = _centre(seg, where, values, ts)
    if centre is not None and kind == "free_runs":
        raise ExcitationProtocolError(f"{where}.centre: a free run has a constant input; centre is for random "
                                      "and heuristic segments")
    if kind in ("random_every_step", "random_held"):
        n = _steps_of(seg, where, ts)
        hold = _positive_int(_need(seg, "hold", where), f"{where}.hold") if kind == "random_held" else 1
        episodes = []
        for reset in _resets(seg, where):  # one episode per initial state, inputs drawn in that order
            levels = rng.choice(values, -(-n // hold))
            u = tuple(float(v) for v in np.repeat(levels, hold)[:n])
            episodes.append(PlannedEpisode(kind, reset, n, u, centre=centre))
        return episodes
    if kind == "free_runs":
        n = _steps_of(seg, where, ts)
        u0 = _float(seg.get("u", 0.0), f"{where}.u")
        states = _need(seg, "initial_states", where)
        if not isinstance(states, list) or not states:
            raise ExcitationProtocolError(f"{where}.initial_states: must be a non-empty list of states")
        return [
            PlannedEpisode(kind, _floats(s, f"{where}.initial_states[{j}]"), n, (u0,) * n)
            for j, s in enumerate(states)
        ]
    if kind == "heuristic":
        name = _need(seg, "name", where)
        if not isinstance(name, str) or name not in HEURISTICS:
            raise ExcitationProtocolError(f"{where}.name: unknown heuristic {name!r}; known: {sorted(HEURISTICS)}")
        n = _steps_of(seg, where, ts)
        return [PlannedEpisode(kind, _parse_reset(seg, where), n, None, name, centre)]
    raise ExcitationProtocolError(
        f"{where}.type: unknown segment type {kind!r}; known: random_every_step, "
        "random_held, free_runs, heuristic"
    )


def parse_protocol(doc: dict, source: str = "<protocol>", seed: int | None = None) -> Protocol:
    """A Protocol from a loaded YAML document; ``seed`` overrides the file's."""
    if not isinstance(doc, dict):
        raise ExcitationProtocolError(f"{source}: expected a mapping at the top level")
    if doc.get("format") != FORMAT:
        raise ExcitationProtocolError(f"{source}: field 'format' must be {FORMAT!r}, got {doc.get('format')!r}")
    name = str(_need(doc, "name", source))
    plant = str(_need(doc, "plant", source))
    spec = spec_of(plant)
    # The project's plants bring their Ts and action set (symrl_plants.specs); a
    # user's own plant gives them here (ts only where a segment has duration_s).
    if spec is None:
        actions = _floats(_need(doc, "actions", source), f"{source}.actions")
        ts = _positive_float(doc["ts"], f"{source}.ts") if "ts" in doc else None
    else:
        actions = _floats(doc.get("actions", spec.actions), f"{source}.actions")
        ts = spec.ts
        if "ts" in doc and _positive_float(doc["ts"], f"{source}.ts") != spec.ts:
            raise ExcitationProtocolError(f"{source}.ts: the {plant} samples at Ts = {spec.ts} s "
                                          f"(symrl_plants.specs), not {doc['ts']}")
    if seed is None:
        seed = doc.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ExcitationProtocolError(f"{source}.seed: must be a whole number >= 0, got {seed!r}")
    segments = _need(doc, "segments", source)
    if not isinstance(segments, list) or not segments:
        raise ExcitationProtocolError(f"{source}.segments: must be a non-empty list")
    rng = np.random.default_rng(seed)
    episodes = []
    for i, seg in enumerate(segments):
        where = f"{source}.segments[{i}]"
        if not isinstance(seg, dict):
            raise ExcitationProtocolError(f"{where}: must be a mapping")
        episodes += _expand(seg, where, rng, actions, ts)
    return Protocol(name, plant, seed, actions, tuple(episodes))


def load_protocol(path: str | Path, seed: int | None = None) -> Protocol:
    return parse_protocol(read_yaml(path, ExcitationProtocolError, "protocol"), str(path), seed)
