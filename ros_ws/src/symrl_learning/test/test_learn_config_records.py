"""The learn config as nested records loads every shipped config (each preset too) to the settings the flat
``LearnConfig`` of commit d31e426 gave: ``data/learn_config_settings.json`` was written by that code, under its
field names; the format ``symrl.learn/1`` did not change."""

import dataclasses
import json
from pathlib import Path

import pytest
import yaml

from symrl_learning.io.learn_config import load_config

HERE = Path(__file__).resolve().parent
CONFIG = HERE.parent / "config"
BEFORE = json.loads((HERE / "data" / "learn_config_settings.json").read_text())

# The flat field of d31e426 -> where the records hold it now.
MOVED = {
    "selection_outputs": "selection.initial_outputs", "selection_horizon": "selection.horizon",
    "selection_check_top": "selection.check_top", "check_states": "check.initial_states",
    "check_duration_s": "criterion.duration_s", "check_tolerance": "criterion.tolerance",
    "check_reach_within_s": "criterion.reach_within_s", "check_start_at_rest": "criterion.start_at_rest",
    "value_domain": "rows.value_domain", "model_domain": "rows.model_domain", "model_max_step": "rows.max_step",
    "model_skip_after_reset": "rows.skip_after_reset", "model_bounds": "model.bounds",
}


def plain(v):
    """The JSON form the snapshot was written in."""
    if dataclasses.is_dataclass(v):
        return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if hasattr(v, "to_dict"):
        return plain(v.to_dict())
    if isinstance(v, (tuple, list)):
        return [plain(x) for x in v]
    if isinstance(v, dict):
        return {str(k): plain(x) for k, x in v.items()}
    return v


def at(obj, dotted: str):
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def shipped():
    for path in sorted(CONFIG.glob("learn_*.yaml")):
        for preset in [None, *sorted(yaml.safe_load(path.read_text()).get("presets") or {})]:
            yield path, preset


def snapshotted():
    """The configs and presets shipped when the snapshot was written (later ones have tests of their own)."""
    return [(p, s) for p, s in shipped() if f"{p.name}:{s}" in BEFORE]


@pytest.mark.parametrize("path,preset", snapshotted(), ids=lambda v: getattr(v, "name", str(v)))
def test_every_shipped_config_loads_to_the_settings_it_had(path, preset):
    before = BEFORE[f"{path.name}:{preset}"]
    cfg = load_config(path, preset)
    for old, value in before.items():
        if old == "reward":
            assert repr(cfg.reward) == value
        elif old in ("model", "value"):  # the fields each section has now (the rest were the other's)
            search = plain(getattr(cfg, old))
            search.pop("bounds", None)  # model.bounds: the flat model_bounds, compared below
            assert search == {k: value[k] for k in search}, old
        else:
            assert plain(at(cfg, MOVED.get(old, old))) == value, old
    assert cfg.criterion.input_delay == cfg.input_delay
    assert len(before) == len(BEFORE["learn_arm.yaml:None"])


def test_every_config_and_preset_of_the_snapshot_is_still_shipped():
    assert len(snapshotted()) == len(BEFORE) == 23
