"""The learn config (symrl.learn/1): every field checked before any work, refusals that name the field."""

import copy
import re
from pathlib import Path

import numpy as np
import pytest

from symrl_learning.io.learn_config import ConfigError, load_config, parse_config
from symrl_learning.io.yamlfile import load_yaml_text

CONFIG = Path(__file__).resolve().parents[1] / "config"


def arm_doc():
    return load_yaml_text((CONFIG / "learn_arm.yaml").read_text())


def refused(doc, *, preset=None):
    with pytest.raises(ConfigError) as err:
        parse_config(doc, "cfg.yaml", preset)
    return str(err.value)


@pytest.mark.parametrize("name", ["arm", "hopper", "pendulum", "cartpole"])
def test_the_shipped_configs_and_all_their_presets_parse(name):
    doc = load_yaml_text((CONFIG / f"learn_{name}.yaml").read_text())
    for preset in [None, *doc.get("presets", {})]:
        cfg = load_config(CONFIG / f"learn_{name}.yaml", preset)
        assert cfg.plant == name and cfg.preset == preset
    paper = load_config(CONFIG / f"learn_{name}.yaml")
    assert paper.model.n_runs == paper.value.n_runs == 30  # Tables I and II
    assert paper.model.n_epochs * paper.model.epoch_length == 30000 and paper.model.population_size == 500


def test_plant_facts_come_from_the_spec():
    arm = parse_config(arm_doc(), "cfg.yaml")
    assert (arm.ts, arm.input_limits) == (0.05, (-5.0, 5.0))
    hopper = load_config(CONFIG / "learn_hopper.yaml")
    assert (hopper.ts, hopper.input_limits) == (0.002, (-200.0, 200.0))


def test_presets_merge_over_the_top_level():
    cfg = parse_config(arm_doc(), "cfg.yaml", "tiny")
    assert cfg.model.population_size == 100 and cfg.model.n_epochs == 2 and cfg.selection.horizon == 40
    assert cfg.model.max_depth == 7  # not in the preset: the top level's
    assert "no preset 'huge'" in refused(arm_doc(), preset="huge")


@pytest.mark.parametrize("where,key", [
    ((), "modle"),
    (("model",), "n_run"),
    (("value",), "gama"),
    (("selection",), "horizons"),
    (("split",), "fraction"),
    (("physical_check",), "duration"),
])
def test_unknown_fields_are_refused_with_their_name(where, key):
    doc = arm_doc()
    node = doc
    for part in where:
        node = node[part]
    node[key] = 1
    msg = refused(doc)
    assert f"unknown field {key!r}" in msg and ".".join(("cfg.yaml",) + where) in msg


def test_a_typo_in_an_unused_preset_is_found_too():
    doc = arm_doc()
    doc["presets"]["small"]["value"]["n_iteration"] = 5
    msg = refused(doc)  # no preset asked for: the paper's settings, but every preset is checked
    assert "preset small" in msg and "unknown field 'n_iteration'" in msg


@pytest.mark.parametrize("change,expect", [
    (lambda d: d["physical_check"].update(duration_s="ten"), "physical_check.duration_s: must be a number, got 'ten'"),
    (lambda d: d["physical_check"].update(tolerance=-0.1), "physical_check.tolerance: must be a finite number"),
    (lambda d: d["physical_check"].update(duration_s=float("nan")), "physical_check.duration_s"),
    (lambda d: d["physical_check"]["initial_states"].__setitem__(2, [1.0]), "physical_check.initial_states[2]: must be 2"),
    (lambda d: d["physical_check"].update(initial_states="all"), "physical_check.initial_states: must be a list"),
    (lambda d: d["selection"].update(horizon=0), "selection.horizon: must be an integer >= 1"),
    (lambda d: d["selection"].update(initial_outputs=[[0.1, 0.2]]), "selection.initial_outputs[0]: must be 1"),
    (lambda d: d["model"].update(population_size="big"), "model.population_size"),
    (lambda d: d["model"].update(functions=["mul", "tanh"]), "model.functions: unknown function 'tanh'"),
    (lambda d: d["model"].update(method="neural"), "model.method: must be one of ['sngp', 'least_squares', 'sindy', 'operon']"),
    (lambda d: d["model"].update(degree=0), "model.degree: must be an integer >= 1"),
    (lambda d: d["value"].update(gamma=1.5), "value.gamma"),
    (lambda d: d["value"].update(domain={"beta": [0, 1]}), "'beta' is not an output"),
    (lambda d: d["value"].update(domain={"alpha": [1, 0]}), "value.domain.alpha: low must be below high"),
    (lambda d: d["split"].update(train_fraction=1.0), "split.train_fraction"),
    (lambda d: d.update(actions=[-5, 5, 0]), "actions: need at least 2 distinct actions in increasing order"),
    (lambda d: d.update(actions=[-6, 0, 6]), "actions: [-6.0, 6.0] lie outside the input limits [-5.0, 5.0]"),
    (lambda d: d.update(input_delay=-1), "input_delay: must be an integer >= 0"),
    (lambda d: d.update(layout={"outputs": ["alpha"], "ny": 0, "nu": 2}), "layout.ny: must be an integer in 1..1000"),
    (lambda d: d.update(layout={"outputs": ["alpha"], "ny": 2, "nu": 2, "lag": 1}), "layout.lag: unknown field"),
    (lambda d: d["reward"].update(output="beta"), "'beta' is not an output"),
    (lambda d: d["reward"].update(colour=1), "reward: unknown field(s) ['colour']"),
    (lambda d: d.update(ts=0.01), "the arm samples at Ts = 0.05 s"),
    (lambda d: d.update(format="symrl.learn/2"), "field 'format' must be 'symrl.learn/1'"),
    (lambda d: d.pop("selection"), "missing field 'selection'"),
])
def test_malformed_fields_are_refused_naming_the_field(change, expect):
    doc = arm_doc()
    change(doc)
    assert expect in refused(doc)


def own_plant_doc():
    doc = arm_doc()
    doc["plant"] = "my_pendulum"
    doc.pop("physical_check")
    return doc


def test_a_plant_of_ones_own_needs_its_facts_in_the_config():
    doc = own_plant_doc()
    assert "cfg.yaml.ts: missing; plant 'my_pendulum' is not one of symrl_plants'" in refused(copy.deepcopy(doc))
    doc["ts"] = 0.02
    assert "cfg.yaml.input_limits: missing" in refused(copy.deepcopy(doc))
    doc["input_limits"] = [-10, 10]
    cfg = parse_config(doc, "cfg.yaml")
    assert (cfg.ts, cfg.input_limits) == (0.02, (-10.0, 10.0))
    doc["input_limits"] = [10, -10]
    assert "input_limits: must be finite with low < high" in refused(copy.deepcopy(doc))
    doc["input_limits"], doc["ts"] = [-10, 10], -1
    assert "cfg.yaml.ts: must be a finite number in (0.0" in refused(copy.deepcopy(doc))


def test_a_physical_check_needs_a_simulation_model_but_its_criterion_serves_any_plant():
    doc = own_plant_doc()
    doc.update(ts=0.05, input_limits=[-5, 5], physical_check={"initial_states": [[0.0, 0.0]]})
    assert "physical_check.initial_states: the plant 'my_pendulum' has no simulation model" in refused(doc)
    # Without starts, the criterion is the config's: selection.check_top judges by it on the model.
    doc["physical_check"] = {"duration_s": 8.0, "tolerance": 0.2, "reach_within_s": 3.0,
                             "keep_within": {"alpha": [-1.0, 7.0]}}
    cfg = parse_config(doc, "cfg.yaml")
    assert cfg.check.initial_states == ()
    assert (cfg.criterion.duration_s, cfg.criterion.tolerance, cfg.criterion.reach_within_s) == (8.0, 0.2, 3.0)
    assert cfg.criterion.keep_within == (("alpha", -1.0, 7.0),)
    doc["physical_check"]["keep_within"] = {"beta": [0, 1]}
    assert "beta" in refused(doc)
    doc["physical_check"]["keep_within"] = {"alpha": [1, 0]}
    assert "low must be below high" in refused(doc)


def test_a_plant_specs_output_limits_join_the_criterion():
    cfg = load_config(CONFIG / "learn_cartpole.yaml")
    assert cfg.criterion.keep_within == (("x", -1.5, 1.5),)  # the track's end stops (symrl_plants.specs)
    assert "x inside (-1.5, 1.5)" in cfg.criterion.describe()


@pytest.mark.parametrize("section,size,least", [("model", 77, 78), ("value", 60, 78)])
def test_a_population_too_small_for_the_inputs_is_refused_before_work_starts(section, size, least):
    """Eight model inputs (x, theta three lags each, u[k-1], u[k]; V: x's lags, sin, cos and two steps of
    theta, u[k-1]) and the search's 70 fixed nodes need 78."""
    doc = load_yaml_text((CONFIG / "learn_cartpole.yaml").read_text())
    doc[section]["population_size"] = size
    message = refused(doc)
    assert f"{section}.population_size" in message and f"at least {least}" in message
    doc[section]["population_size"] = least
    parse_config(doc, "cfg.yaml")


def test_unreadable_files_are_clear_errors(tmp_path):
    with pytest.raises(ConfigError, match="cannot read config"):
        load_config(tmp_path / "missing.yaml")
    (tmp_path / "bad.yaml").write_text("format: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(tmp_path / "bad.yaml")


def test_yaml_1_1_boolean_words_are_words_keys_read_and_flags_refused_naming_the_fix(tmp_path):
    """YAML 1.1 reads on/off/yes/no as booleans; the config reader keeps them words (YAML 1.2)."""
    text = (CONFIG / "learn_arm.yaml").read_text()
    reward = "reward: {type: quadratic, on: next, terms: [{output: alpha, reference: 0.785}, {input: true}]}"
    path = tmp_path / "on.yaml"
    path.write_text(re.sub(r"^reward: .*$", reward, text, count=1, flags=re.M))
    assert load_config(path).reward.on == "next"  # the key `on` is the word; True would be an unknown field
    path.write_text(path.read_text().replace("{input: true}", "{input: yes}"))
    with pytest.raises(ConfigError, match=r"on\.yaml\.reward\.terms\[1\]\.input: must be true or false, got 'yes'"):
        load_config(path)
    path.write_text(text.replace("  tolerance: 0.1", "  tolerance: 0.1\n  start_at_rest: on"))
    with pytest.raises(ConfigError, match=r"physical_check\.start_at_rest: .*got 'on'; use true or false \('on' is"):
        load_config(path)
    path.write_text(text.replace("seed: 0\n", "seed: 0\nseed: 1\n", 1))
    with pytest.raises(ConfigError, match=r"on\.yaml: not valid YAML: .*duplicate key 'seed'"):
        load_config(path)


def narx_data():
    """Two episodes of alpha; one step of 1.0 rad (a glitch) at k = 5 of the first."""
    from symrl_learning.core.narx import Episode, NarxLayout, build_dataset

    y = np.linspace(0.0, 0.9, 10)[:, None]
    y[5, 0] += 1.0
    eps = [Episode(y, np.zeros(9), "a", 0), Episode(np.linspace(2.0, 2.9, 10)[:, None], np.zeros(9), "b", 0)]
    return build_dataset(eps, NarxLayout(("alpha",), 2, 2))


def test_model_row_rules_keep_bad_rows_out_and_count_them():
    doc = arm_doc()
    doc["model"].update(domain={"alpha": [-1.0, 2.5]}, max_step={"alpha": 0.5}, skip_after_reset=1)
    cfg = parse_config(doc, "cfg.yaml")
    data = narx_data()  # rows k = 1..8 of each episode: 16 rows
    keep, dropped = cfg.rows.model_rows(cfg.layout, data)
    # max_step: the rows whose lags or target touch the glitch at k = 5 (k = 4, 5, 6) of episode a;
    # domain: episode b's rows with alpha above 2.5; skip_after_reset: k = 1 of each episode (first_row is 1).
    assert dropped["max_step alpha"] == 3
    assert dropped["domain alpha"] == int(np.count_nonzero(np.linspace(2.0, 2.9, 10)[1:10] > 2.5))
    assert keep.sum() == 16 - sum(dropped.values())
    assert not keep[(data.episode == 0) & (data.k == 1)].any() and not keep[(data.episode == 0) & (data.k == 5)].any()
    assert keep[(data.episode == 0) & (data.k == 2)].all()
    plain = parse_config(arm_doc(), "cfg.yaml")
    keep, dropped = plain.rows.model_rows(plain.layout, data)
    assert keep.all() and dropped == {}


def test_model_row_rules_are_checked():
    for change, why in ((lambda m: m.update(max_step={"alpha": -1}), "model.max_step.alpha: must be a finite number"),
                        (lambda m: m.update(max_step={"beta": 1}), "'beta' is not an output"),
                        (lambda m: m.update(skip_after_reset=-2), "skip_after_reset: must be an integer >= 0"),
                        (lambda m: m.update(domain={"alpha": [3, 1]}), "model.domain.alpha: low must be below high")):
        doc = arm_doc()
        change(doc["model"])
        assert why in refused(doc)


def test_angles_declare_periodic_outputs_for_the_reward():
    doc = arm_doc()
    doc["angles"] = ["alpha"]
    cfg = parse_config(doc, "cfg.yaml")
    assert cfg.angles == ("alpha",) and cfg.reward.angles == ("alpha",)
    assert cfg.reward.to_dict()["type"] == "quadratic"  # the short form cannot carry angles
    assert parse_config(arm_doc(), "cfg.yaml").reward.angles == ()  # the paper's behaviour: raw angles
    doc["angles"] = ["beta"]
    assert "angles: must list outputs" in refused(doc)
    hopper = load_yaml_text((CONFIG / "learn_hopper.yaml").read_text())
    hopper["angles"] = ["y1"]
    assert "['y1'] are not angles of the hopper" in refused(hopper)


def test_the_swing_up_config_parses_as_its_own_task():
    for preset in [None, "demo", "small"]:
        cfg = load_config(CONFIG / "learn_arm_swingup.yaml", preset)
        assert cfg.plant == "arm" and cfg.angles == ("alpha",) and cfg.actions == tuple(range(-3, 4))
        assert cfg.reward.reference == pytest.approx(np.pi) and cfg.criterion.reach_within_s == 10.0
        assert cfg.criterion.start_at_rest
    paper = load_config(CONFIG / "learn_arm.yaml")
    assert paper.criterion.reach_within_s == 5.0 and not paper.criterion.start_at_rest  # the paper's arm claim, as run
    doc = arm_doc()
    doc["physical_check"]["start_at_rest"] = "yes"
    assert "physical_check.start_at_rest: must be true or false" in refused(doc)


def test_max_cancellation_bounds_the_model_by_default_not_v_and_is_checked():
    paper = load_config(CONFIG / "learn_arm.yaml")
    assert paper.model.max_cancellation == 1e4 and paper.value.max_cancellation is None
    doc = arm_doc()
    doc["model"]["max_cancellation"] = None  # null: no bound
    assert parse_config(doc, "cfg.yaml").model.max_cancellation is None
    doc["model"]["max_cancellation"] = 1000
    assert parse_config(doc, "cfg.yaml").model.max_cancellation == 1000.0
    doc["model"]["max_cancellation"] = 0.5
    assert "model.max_cancellation: must be a finite number in (1.0" in refused(doc)


def test_extra_library_terms_are_checked_against_the_layout():
    doc = arm_doc()
    doc["model"].update(method="least_squares", features=["sign(alpha[k] - alpha[k-1])"])
    assert parse_config(doc, "cfg.yaml").model.features == ("sign(alpha[k] - alpha[k-1])",)
    doc["model"]["features"] = ["sign(alpha[k] - beta[k])"]
    assert "model.features[0]: 'sign(alpha[k] - beta[k])'" in refused(doc)
    doc["model"]["features"] = ["tanh(alpha[k])"]
    assert "model.features[0]" in refused(doc)
    doc["model"].update(method="sngp", features=["sin(alpha[k])"])
    assert "model.features: only the library learners" in refused(doc)


def test_selection_check_top_is_off_by_default_and_checked():
    assert load_config(CONFIG / "learn_arm.yaml").selection.check_top == 0  # the paper's selection: by reward
    assert load_config(CONFIG / "learn_arm_swingup.yaml").selection.check_top == 20
    doc = arm_doc()
    doc["selection"]["check_top"] = 5
    assert parse_config(doc, "cfg.yaml").selection.check_top == 5
    doc["selection"]["check_top"] = -1
    assert "selection.check_top: must be an integer >= 0, got -1" in refused(doc)


def test_selection_models_judge_check_top_and_need_as_many_model_runs():
    assert load_config(CONFIG / "learn_arm.yaml").selection.models == 1  # the selected model alone
    doc = arm_doc()
    doc["selection"].update(check_top=5, models=2)
    assert parse_config(doc, "cfg.yaml").selection.models == 2
    doc["selection"]["models"] = 3  # the tiny preset has 2 model runs: every preset is checked
    assert "(preset tiny).selection.models: 3 process models to judge on" in refused(doc)
    doc["selection"]["models"] = 0
    assert "selection.models: must be an integer >= 1, got 0" in refused(doc)
    doc["selection"].update(models=2, check_top=0)
    assert "selection.models: 2 models judge selection.check_top; set check_top too" in refused(doc)
    doc["selection"].update(check_top=5, models=doc["model"]["n_runs"] + 1)
    assert f"selection.models: {doc['model']['n_runs'] + 1} process models to judge on" in refused(doc)
    doc["selection"]["models"] = 2
    doc["model"]["method"] = "least_squares"
    assert "but model.method least_squares gives 1" in refused(doc)


def test_value_start_is_zero_by_default_and_baseline_needs_a_plant_with_one():
    paper = load_config(CONFIG / "learn_hopper.yaml")
    assert paper.value.start == "zero" and paper.value.n_iterations == 100  # the paper's V_0 = 0
    story = load_config(CONFIG / "learn_hopper.yaml", "story")
    assert story.value.start == "baseline" and story.value.start_generations == 2000
    assert story.value.n_iterations == 0 and story.selection.horizon == 5000
    doc = load_yaml_text((CONFIG / "learn_hopper.yaml").read_text())
    doc["value"].update(start="baseline")
    del doc["value"]["n_iterations"]
    cfg = parse_config(doc, "cfg.yaml")
    assert cfg.value.n_iterations == 0 and cfg.value.start_generations == 2000  # V_0 alone, by default
    doc["value"]["start_generations"] = 0
    assert "value.start_generations: must be an integer >= 1, got 0" in refused(doc)
    doc["value"].update(start="heuristic", start_generations=100)
    assert "value.start: must be one of ['zero', 'baseline'], got 'heuristic'" in refused(doc)
    doc["value"]["start"] = "zero"
    assert "value.start_generations: only with cfg.yaml.value.start baseline" in refused(doc)
    del doc["value"]["start_generations"]
    assert "value: missing field 'n_iterations'" in refused(doc)  # from 0, value iteration needs its iterations
    doc = arm_doc()
    doc["value"]["start"] = "baseline"
    assert "value.start: baseline needs a plant with a baseline controller" in refused(doc)
