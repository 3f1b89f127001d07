"""Your own plant, as a new user brings it: the template node of docs/howto/own-plant.md through the whole stack.

The plant is the "minimal template" of docs/howto/own-plant.md (a damped pendulum, not one of
symrl_plants), taken from that page and run as a process. symrl's own nodes
do the rest: excitation and recorder (a protocol that gives the plant's Ts and
actions), learn (a config that gives its Ts and input limits), then
``evaluate --engine ros --attach``, which starts the policy node on the running
plant and resets it to each start.
"""

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from symrl_common.processes import NodeGroup, executable, ros_args
from symrl_learning.io.bags import read_custom_data, read_measurements
from symrl_learning.io.yamlfile import load_yaml_text

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
STARTS = [[0.0, 0.0], [1.0, 0.0], [-0.5, 0.0], [2.0, 0.0]]
MIN_REACHED = 3  # of 4; see the closing note of the "your own plant" issue for the measured figures
PROTOCOL = {"format": "symrl.protocol/1", "name": "my_pendulum_random", "plant": "my_pendulum", "ts": 0.05,
            "actions": [-2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0], "seed": 1,
            "segments": [{"type": "random_every_step", "steps": 400},
                         {"type": "random_held", "steps": 300, "hold": 10},
                         {"type": "free_runs", "steps": 40, "u": 0.0,
                          "initial_states": [[0.5, 0.0], [1.5, 0.0], [-1.0, 0.0], [2.5, 0.0]]}]}


def config():
    arm = load_yaml_text((ROOT / "ros_ws/src/symrl_learning/config/learn_arm.yaml").read_text())
    cfg = {key: arm[key] for key in ("format", "min_rows", "split", "seed", "model", "value")}
    cfg["value"].pop("domain")
    cfg.update(name="my_pendulum", plant="my_pendulum", ts=0.05, input_limits=[-2.0, 2.0],
               layout={"outputs": ["theta"], "ny": 2, "nu": 2}, actions=PROTOCOL["actions"],
               reward={"type": "quadratic_tracking", "output": "theta", "reference": 0.5},
               selection={"initial_outputs": [[0.0], [1.0], [-0.5], [2.0], [0.5]], "horizon": 200},
               presets={"small": arm["presets"]["small"]})
    return cfg


def template() -> str:
    text = (ROOT / "docs" / "howto" / "own-plant.md").read_text()
    match = re.search(r"```python\n(# my_pendulum\.py:.*?)```", text, re.S)
    assert match, "the template node of docs/howto/own-plant.md is gone"
    return match.group(1)


@pytest.fixture(scope="module")
def plant(ros_domain_module, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("own")
    (tmp / "my_pendulum.py").write_text(template())
    log = open(tmp / "plant.log", "w")
    proc = subprocess.Popen([sys.executable, str(tmp / "my_pendulum.py")], stdout=log, stderr=subprocess.STDOUT)
    yield tmp, proc
    proc.terminate()
    proc.wait(10)


def wait_for_recorder(tmp, timeout_s=30.0):
    """Until the recorder's log says it records, then 2 s more for the match to complete."""
    log = tmp / "logs" / "recorder.log"
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not (log.exists() and "recording" in log.read_text()):
        time.sleep(0.1)
    time.sleep(2.0)


@pytest.fixture(scope="module")
def learnt(plant):
    tmp, proc = plant
    (tmp / "protocol.yaml").write_text(yaml.safe_dump(PROTOCOL))
    (tmp / "learn.yaml").write_text(yaml.safe_dump(config()))
    bag = tmp / "bag"
    with NodeGroup(tmp / "logs") as group:
        rec = group.start("recorder", [executable("symrl_learning", "recorder"),
                                       *ros_args(output=str(bag), custom_data=["plant=my_pendulum"])])
        # The template plant does not wait for subscribers (plant_sim does): give the recorder's side of
        # the match time to complete before the protocol's first step, as docs/howto/own-plant.md says (under load
        # a bag once began at step 100).
        wait_for_recorder(tmp)
        exc = group.start("excitation", [executable("symrl_learning", "excitation"),
                                         *ros_args(protocol=str(tmp / "protocol.yaml"), mode="lockstep")],
                          expect_exit=True)
        assert group.wait(exc, timeout_s=300) == 0, group.tail(exc)
        group.stop(rec)
    assert proc.poll() is None, (tmp / "plant.log").read_text()
    res = subprocess.run([executable("symrl_learning", "learn"), str(bag), "--config", str(tmp / "learn.yaml"),
                          "--preset", "small", "--jobs", "2", "--out", str(tmp / "learn")],
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    return tmp, bag


def test_the_recording_of_a_plant_of_ones_own(learnt):
    tmp, bag = learnt
    meas = read_measurements(bag)
    assert meas.names == ("theta",) and read_custom_data(bag)["plant"] == "my_pendulum"
    assert len(meas) >= 401 + 301 + 4 * 41
    summary = (tmp / "learn" / "report" / "summary.md").read_text()
    assert "paper" not in summary.lower()  # the paper's figures only beside the paper's plants


def test_evaluate_attached_to_the_running_plant_reaches_the_reference(learnt):
    tmp, _ = learnt
    policy = json.loads((tmp / "learn" / "policy.json").read_text())
    assert policy["plant"] == "my_pendulum" and policy["ts"] == 0.05 and policy["input_limits"] == [-2.0, 2.0]
    res = subprocess.run([executable("symrl_learning", "evaluate"), str(tmp / "learn" / "policy.json"),
                          "--engine", "ros", "--attach", "--starts", json.dumps(STARTS), "--duration", "8",
                          "--out", str(tmp / "evaluate")], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    results = json.loads((tmp / "evaluate" / "results.json").read_text())
    assert results["attach"] and [r["initial_state"] for r in results["results"]] == STARTS
    reached = [r for r in results["results"] if r["reached"]]
    assert len(reached) >= MIN_REACHED, results["results"]


def test_a_pure_evaluation_of_a_plant_without_a_model_is_refused(learnt):
    tmp, _ = learnt
    res = subprocess.run([executable("symrl_learning", "evaluate"), str(tmp / "learn" / "policy.json"),
                          "--out", str(tmp / "pure")], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "has no simulation model" in res.stderr and "--attach" in res.stderr
