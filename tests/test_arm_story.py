"""The README's main job end to end (tiny preset), and what its bag and artifacts hold.

One run of scripts/demo.sh is shared by the tests of this module: the real
plant_sim, excitation, recorder and policy nodes as processes.
"""

import json
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from symrl_learning.io.bags import read_custom_data, read_measurements
from symrl_learning.cli.evaluate import evaluate
from symrl_learning.cli.learn import main as learn_main
from symrl_learning.io.policy_file import load_policy
from symrl_learning.io.excitation_protocol import load_protocol
from symrl_plants.specs import make_plant

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "ros_ws" / "src" / "symrl_learning" / "config"


@pytest.fixture(scope="module")
def story(ros_domain_module, tmp_path_factory):
    out = tmp_path_factory.mktemp("story") / "arm"
    res = subprocess.run([str(ROOT / "scripts" / "demo.sh"), "--preset", "tiny", "--out", str(out)],
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    print(res.stdout[-2500:])
    return out, res.stdout


def test_demo_prints_the_table_and_where_things_are(story):
    out, stdout = story
    assert "Process model (validation RMSE over runs)" in stdout
    assert "4.43e-03" in stdout or "0.00443" in stdout  # the paper's figure beside ours
    assert "Closed loop over ROS" in stdout and "starts ok" in stdout
    for path in ("bag/metadata.yaml", "learn/model.json", "learn/policy.json", "learn/report/summary.md",
                 "learn/report/rewards.png", "evaluate/results.json", "evaluate/runs_00.png", "evaluate/bag"):
        assert (out / path).exists(), path
    load_policy(out / "learn" / "policy.json")  # loadable


def test_the_bag_holds_exactly_what_the_dynamics_give(story):
    out, _ = story
    bag = out / "bag"
    assert read_custom_data(bag) == {"plant": "arm", "protocol": "arm_paper"}
    meas = read_measurements(bag)
    protocol = load_protocol(CONFIG / "protocol_arm.yaml", seed=0)
    arm = make_plant("arm")
    # The plant's own step 0 (before the first reset) may or may not be recorded.
    starts = [i for i in range(len(meas)) if meas.step[i] == 0]
    episodes = [(a, b) for a, b in zip(starts, starts[1:] + [len(meas)]) if b - a > 1]
    assert len(episodes) == len(protocol.episodes) == 16
    for (a, b), ep in zip(episodes, protocol.episodes):
        x0 = arm.default_state if ep.reset == "default" else ep.reset
        expected = arm.simulate(x0, ep.inputs)[:, 0]
        np.testing.assert_array_equal(meas.y[a:b, 0], expected)
        np.testing.assert_array_equal(meas.u_applied[a + 1:b], ep.inputs)


def test_ros_lockstep_run_matches_the_pure_engine_exactly(story, tmp_path):
    out, _ = story
    ros = json.loads((out / "evaluate" / "results.json").read_text())
    assert ros["engine"] == "ros" and ros["mode"] == "lockstep"
    _, runs, _, _ = evaluate(out / "learn" / "policy.json", "arm", "pure", duration_s=ros["duration_s"],
                             out=tmp_path / "pure")
    for run, traj in zip(runs, ros["trajectories"]):
        np.testing.assert_array_equal(run.y, np.array(traj["y"]))
        np.testing.assert_array_equal(run.u, np.array(traj["u"]))


def test_learner_refuses_bad_bags_and_configs(story, tmp_path, capsys):
    out, _ = story
    bag = str(out / "bag")
    cfg = str(CONFIG / "learn_arm.yaml")
    tiny = ["--preset", "tiny"]
    cases = [
        ([str(tmp_path / "nope"), "--config", cfg, *tiny], "nope"),
        ([bag, "--config", str(CONFIG / "learn_hopper.yaml"), *tiny], "do not fit the config's layout"),
        ([bag, "--config", cfg, "--preset", "huge"], "no preset 'huge'"),
    ]
    for name, edit, why in (("reward.yaml", ("reward", "output", "beta"), "'beta' is not an output"),
                            ("topic.yaml", (None, "topic", "/elsewhere"), "no topic /elsewhere"),
                            ("delay.yaml", (None, "input_delay", -1), "input_delay: must be an integer >= 0")):
        doc = yaml.safe_load(Path(cfg).read_text())
        section, key, value = edit
        (doc[section] if section else doc)[key] = value
        (tmp_path / name).write_text(yaml.safe_dump(doc))
        cases.append(([bag, "--config", str(tmp_path / name), *tiny], why))
    for i, (args, why) in enumerate(cases):
        rc = learn_main(args + ["--out", str(tmp_path / f"o{i}")])
        err = capsys.readouterr().err
        assert rc == 2 and why in err, (args, err)
        assert not (tmp_path / f"o{i}").exists()
    # An existing output is never overwritten.
    assert learn_main([bag, "--config", cfg, "--preset", "tiny", "--out", str(out / "learn")]) == 2
    assert "exists" in capsys.readouterr().err


def test_ctrl_c_stops_the_learner_at_once_and_leaves_nothing_finished(story, tmp_path):
    out, _ = story
    exe = ROOT / "ros_ws" / "install" / "symrl_learning" / "lib" / "symrl_learning" / "learn"
    log = tmp_path / "learn.log"
    with open(log, "w") as f:
        proc = subprocess.Popen([str(exe), str(out / "bag"), "--config", str(CONFIG / "learn_arm.yaml"),
                                 "--preset", "demo", "--jobs", "2", "--out", str(tmp_path / "o")],
                                stdout=f, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60
        while "[model alpha]" not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert proc.poll() is None, log.read_text()
        time.sleep(1.0)  # the worker processes are busy with runs now
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        rc = proc.wait(timeout=30)
        stopped_in = time.monotonic() - t0
    finally:
        proc.kill()
    # A demo-preset model run takes ~15 s and 4 are queued: waiting for them would take far longer.
    assert rc == 130 and stopped_in < 10, (rc, stopped_in, log.read_text())
    assert "interrupted" in log.read_text()
    assert not (tmp_path / "o").exists()
