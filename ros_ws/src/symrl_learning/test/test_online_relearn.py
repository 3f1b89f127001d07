"""The online learner's relearn (pipeline/online.py) without ROS: each relearn's model runs continue from
the populations the last one left in populations.json; a file that cannot be continued starts them afresh
and says why, and a file that is not a populations file is refused by field."""

import json
from pathlib import Path

import pytest

from symrl_learning.cli.learn import main as learn_main
from symrl_learning.io.jsonfile import ArtifactError
from symrl_learning.io.learn_config import load_config
from symrl_learning.io.populations_file import load_populations
from symrl_learning.parallel import InlineExecutor
from symrl_learning.pipeline.online import (
    POPULATIONS,
    OnlineSettings,
    append_history,
    read_history,
    relearn,
    running_policy,
)
from symrl_learning.report.summary import online_table

pytestmark = pytest.mark.slow

CONFIG = Path(__file__).resolve().parents[1] / "config"
TINY_EPOCHS = 2  # learn_arm.yaml, preset tiny: model n_epochs


@pytest.fixture(scope="module")
def arm(tmp_path_factory, simulated_bag):
    tmp = tmp_path_factory.mktemp("relearn")
    base, batch = tmp / "base", tmp / "batch"
    simulated_bag(base, "arm", CONFIG / "protocol_arm.yaml", 0)
    simulated_bag(batch, "arm", CONFIG / "protocol_arm.yaml", 1)
    assert learn_main([str(base), "--config", str(CONFIG / "learn_arm.yaml"), "--preset", "tiny",
                       "--out", str(tmp / "learn")]) == 0
    return load_config(CONFIG / "learn_arm.yaml", "tiny"), base, batch, tmp / "learn" / "policy.json"


def epochs(out: Path) -> list[int]:
    _, outputs = load_populations(out / POPULATIONS)
    return [state["epochs_done"] for state in outputs["alpha"]]


def test_each_relearn_continues_the_last_one_s_populations(arm, tmp_path):
    cfg, base, batch, policy = arm
    out = tmp_path / "online"
    first = relearn(cfg, [base], [batch], policy, out, 1, InlineExecutor())
    assert first["model_start"] == "afresh (no populations yet)"
    assert epochs(out) == [TINY_EPOCHS] * cfg.model.n_runs
    second = relearn(cfg, [base], [batch], first["candidate"], out, 2, InlineExecutor())
    assert second["model_start"] == f"continued from {out / POPULATIONS}"
    assert epochs(out) == [2 * TINY_EPOCHS] * cfg.model.n_runs
    # Switched off: afresh every time.
    fresh = relearn(cfg, [base], [batch], policy, tmp_path / "fresh", 1, InlineExecutor(),
                    OnlineSettings(warm_populations=False))
    assert fresh["model_start"] == "afresh" and not (tmp_path / "fresh" / POPULATIONS).exists()


def test_a_populations_file_that_cannot_be_continued_starts_afresh_and_says_why(arm, tmp_path):
    cfg, base, batch, policy = arm
    out = tmp_path / "online"
    out.mkdir()
    (out / POPULATIONS).write_text('{"format": "symrl.populations/1", "search": {}, "outputs": {"alpha": [')
    fig = relearn(cfg, [base], [batch], policy, out, 1, InlineExecutor())
    assert fig["model_start"].startswith(f"afresh ({out / POPULATIONS}: <json>: not valid JSON"), fig["model_start"]
    assert epochs(out) == [TINY_EPOCHS] * cfg.model.n_runs  # written anew, whole
    # Made with another search (here another function set): not continued.
    doc = json.loads((out / POPULATIONS).read_text())
    doc["search"]["function_set"] = ["add"]
    (out / POPULATIONS).write_text(json.dumps(doc))
    fig = relearn(cfg, [base], [batch], policy, out, 2, InlineExecutor())
    assert fig["model_start"] == f"afresh ({out / POPULATIONS} was made with other function_set)"


def test_a_file_that_is_not_a_populations_file_is_refused_by_field(arm, tmp_path):
    cfg, base, batch, policy = arm
    out = tmp_path / "online"
    relearn(cfg, [base], [batch], policy, out, 1, InlineExecutor())
    doc = json.loads((out / POPULATIONS).read_text())
    doc["outputs"]["alpha"][1]["population"]["nodes"][3][0] = 99  # no such function
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ArtifactError, match=r"bad.json: outputs.alpha\[1\]: population.nodes\[3\]: function 99"):
        load_populations(bad)
    bad.write_text(json.dumps({**doc, "format": "symrl.model/1"}))
    with pytest.raises(ArtifactError, match="bad.json: format: expected 'symrl.populations/1'"):
        load_populations(bad)


def test_the_history_read_back_gives_the_policy_running_and_its_table(tmp_path):
    path = tmp_path / "online.jsonl"
    assert running_policy([], "start.json") == Path("start.json")
    entries = [dict(batch=1, samples=100, decision="swapped", candidate="p/0001.json", wall_s=20.0,
                    candidate_reward=-70.0, candidate_reached_on_new=16, model_check_starts=16,
                    candidate_on_plant={"reached": 16, "starts": 16}),
               dict(batch=2, samples=200, decision="refused", candidate="p/0002.json", wall_s=21.0),
               dict(batch=3, samples=300, decision="error", candidate="p/0003.json", wall_s=1.0)]
    for e in entries:
        append_history(path, e)
    history = read_history(path)
    assert [h["batch"] for h in history] == [1, 2, 3]
    assert running_policy(history, "start.json") == Path("p/0001.json")  # refusals and errors swap nothing
    table = online_table(history, on_plant="on the plant").splitlines()
    assert table[0].count("|") == 9 and "| 1-1 | 100 |" in table[2] and "| 16 / - of 16 |" in table[2]
    assert "| 16 of 16 |" in table[2] and "? of ?" in table[3] and online_table(history).splitlines()[0].count("|") == 8
