"""The README's main job end to end: the learnt controller must reach pi/4 over ROS.

One run of scripts/demo.sh is shared by the tests of this module: the real
plant_sim, excitation, recorder and policy nodes as processes, at the arm's
``small`` preset with seed STORY_SEED (bag and learner). The bag is recorded in
lockstep, so it, and hence every artifact, is the same on every run of the
same code; what is asserted is the outcome: how many of the paper's 16 starts
the policy node drives to pi/4 within 5 s and keeps there, over ROS.

Why MIN_REACHED is what it is: measured with this preset on this machine, 30
learner seeds on one recorded bag and 10 seeds on each of two other recordings
(the figures in the closing note of the "one house" issue); a seed that fails
gets 0 (the selected V parks the arm off the tolerance), a seed that works
gets 16 of 16. 14 leaves room for a start or two lost to a change in the
numerics; a controller that does not work reaches none.
"""

import json
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from symrl_common.processes import executable
from symrl_learning.cli.evaluate import evaluate
from symrl_learning.cli.learn import main as learn_main
from symrl_learning.core.criterion import Criterion
from symrl_learning.io.bags import read_custom_data, read_measurements
from symrl_learning.io.excitation_protocol import load_protocol
from symrl_learning.io.policy_file import load_policy
from symrl_plants.specs import make_plant

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "ros_ws" / "src" / "symrl_learning" / "config"
STORY_PRESET, STORY_SEED = "small", 0
MIN_REACHED = 14  # of 16: see the module's docstring


@pytest.fixture(scope="module")
def story(ros_domain_module, tmp_path_factory):
    out = tmp_path_factory.mktemp("story") / "arm"
    res = subprocess.run([str(ROOT / "scripts" / "demo.sh"), "--preset", STORY_PRESET, "--seed", str(STORY_SEED),
                          "--out", str(out)], capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    print(res.stdout[-2500:])
    return out, res.stdout


def test_the_learnt_policy_reaches_pi_over_4_over_ros(story):
    out, _ = story
    ros = json.loads((out / "evaluate" / "results.json").read_text())
    assert ros["engine"] == "ros" and len(ros["results"]) == 16
    reached = [r for r in ros["results"] if r["reached"]]
    assert len(reached) >= MIN_REACHED, [(r["initial_state"][0], r["settle_time"]) for r in ros["results"]]
    # Reached means: within 0.1 rad of pi/4 from some time within 5 s to the end of the 10 s run.
    for r in reached:
        assert r["settle_time"] <= 5.0 and r["steady_state_error"] < 0.1
        traj = np.array(ros["trajectories"][ros["results"].index(r)]["y"])[:, 0]
        assert np.all(np.abs(traj[int(round(r["settle_time"] / 0.05)):] - np.pi / 4) < 0.1)
    learnt = json.loads((out / "learn" / "report" / "summary.json").read_text())
    assert sum(r["reached"] for r in learnt["physical_check"]) == len(reached)  # the pure engine agrees


def test_demo_prints_the_table_and_where_things_are(story):
    out, stdout = story
    assert "Process model (validation RMSE over runs)" in stdout
    assert "Closed loop over ROS" in stdout
    for path in ("bag/metadata.yaml", "learn/model.json", "learn/policy.json", "learn/report/summary.md",
                 "learn/report/rewards.png", "evaluate/results.json", "evaluate/runs_00.png", "evaluate/bag"):
        assert (out / path).exists(), path
    load_policy(out / "learn" / "policy.json")  # loadable


def test_the_bag_holds_exactly_what_the_dynamics_give(story):
    out, _ = story
    bag = out / "bag"
    protocol = load_protocol(CONFIG / "protocol_arm.yaml", seed=STORY_SEED)
    assert read_custom_data(bag) == {"plant": "arm", "protocol": "arm_paper",
                                     "episode_samples": ",".join(str(e.steps + 1) for e in protocol.episodes)}
    meas = read_measurements(bag)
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
    runs = evaluate(out / "learn" / "policy.json", "arm", "pure", Criterion(duration_s=ros["duration_s"]),
                    out=tmp_path / "pure").run
    for i, traj in enumerate(ros["trajectories"]):
        np.testing.assert_array_equal(runs.y[i], np.array(traj["y"]))
        np.testing.assert_array_equal(runs.u[i], np.array(traj["u"]))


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
    exe = executable("symrl_learning", "learn")
    log = tmp_path / "learn.log"
    with open(log, "w") as f:
        proc = subprocess.Popen([str(exe), str(out / "bag"), "--config", str(CONFIG / "learn_arm.yaml"),
                                 "--preset", "demo", "--jobs", "2", "--out", str(tmp_path / "o")],
                                stdout=f, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60
        while "model alpha" not in log.read_text() and time.monotonic() < deadline:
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
