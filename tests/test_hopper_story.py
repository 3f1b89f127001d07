"""The hopper end to end: record the paper's protocol over ROS, learn, and the policy node must keep it hopping.

plant_sim (hopper, lockstep), the excitation node and a recorder make the bag
(15 000 samples); ``learn`` at the hopper's ``story`` preset with seed 0; then
the policy node drives plant_sim over ROS in lockstep from the paper's two
starts (the default state and a ground contact) for 10 s each.

Why the ``story`` preset and not the paper's learner on a small budget. Until
2026-12-18 the story learnt with the ``small`` preset (SNGP, 4 model runs, 8
value-iteration runs of 30 iterations) and pinned seed 0, the one seed of four
that kept the hopper hopping from both starts. An evolutionary search is
steered by the last bits of its errors, so that pin held only on the CPU it was
measured on: on an AMD EPYC (Zen 2, OpenBLAS on its Haswell kernel) the same
code fitted the foot 10x worse (y2 6.7e-5 against 6.5e-6), the policy hopped
from neither start, and the story ran 14 minutes.

The ``story`` preset fits the process model by least squares (degree 3, the
foot's floor as a clip, ny 2 and nu 2: the contact preset's choices, README
"Outputs with a bound"), a fit with no search in it, so the model does not
depend on the CPU beyond rounding (here y1 1.66e-9, y2 6.69e-8). Value iteration is still SNGP, 8 runs of
100 iterations, and selection scores both of the paper's starts. Measured on
the EPYC on 2026-12-18, on the story's bag, seeds 0 to 8: every seed kept the
hopper hopping from both starts (learn 174-185 s each; this test, 228 s in
all). With 4 runs, seeds 0, 2 and 3 of 0 to 3 did; seed 1 stuck on the ground
start (full thrust held, the body sinking onto the spring), which is why 8.
The outcome is still fixed by the code and the CPU (lockstep bag, seeded
learner); what changed is that it no longer hangs on one lucky seed.
"""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from symrl_common.processes import executable
from symrl_learning.io.bags import read_measurements
from symrl_plants.specs import HOPPER

# The story's fixture records 15000 lockstep samples and learns at the story preset: about 230 s on a quiet
# machine; the suite's 300 s per test is too tight for it.
pytestmark = pytest.mark.timeout(900)

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "ros_ws" / "src" / "symrl_learning" / "config"


@pytest.fixture(scope="module")
def hopper_story(ros_domain_module, tmp_path_factory):
    from symrl_learning.cli.collect import collect
    from symrl_learning.cli.evaluate import evaluate

    out = tmp_path_factory.mktemp("hopper")
    bag = collect(out, "hopper", CONFIG / "protocol_hopper.yaml", "hopper_paper", seed=0)
    res = subprocess.run([executable("symrl_learning", "learn"), str(bag), "--config", str(CONFIG / "learn_hopper.yaml"), "--preset", "story",
                          "--seed", "0", "--jobs", "2", "--out", str(out / "learn")],
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    results, _, _, _ = evaluate(out / "learn" / "policy.json", "hopper", engine="ros", mode="lockstep",
                                duration_s=10.0, out=out / "evaluate")
    return out, bag, results


def test_the_recording_is_the_whole_protocol(hopper_story):
    _, bag, _ = hopper_story
    meas = read_measurements(bag)
    assert meas.names == ("y1", "y2") and len(meas) >= 15000  # 3 x 5000 steps (and each reset's step 0)


def test_the_policy_node_keeps_the_hopper_hopping(hopper_story):
    out, _, results = hopper_story
    ros = json.loads((out / "evaluate" / "results.json").read_text())
    assert [r.initial_state for r in results] == [list(s) for s in HOPPER.starts]
    assert all(r.reached for r in results), [(r.initial_state, r.reached) for r in results]
    # Keeps hopping: the foot clears 5 cm in every second of the last 5 s, from both starts.
    per_s = int(round(1.0 / HOPPER.ts))
    for traj in ros["trajectories"]:
        foot = np.array(traj["y"])[:, 1]
        assert min(foot[i:i + per_s].max() for i in range(len(foot) // 2, len(foot) - per_s + 1, per_s)) > 0.05
    learnt = json.loads((out / "learn" / "report" / "summary.json").read_text())
    assert all(r["reached"] for r in learnt["physical_check"])  # the pure engine agrees


def test_the_free_run_error_is_measured_on_the_rows_before_subsampling(hopper_story):
    out, _, _ = hopper_story
    learnt = json.loads((out / "learn" / "report" / "summary.json").read_text())
    # 3000 of 15000 rows are fitted: free runs of 500 steps (1 s) exist only among the rows before
    # the subsample, which is where they are taken.
    one_s = learnt["multistep"]["1s"]
    assert one_s["horizon"] == 500 and one_s["windows"] > 100
    for name, err in one_s["rmse"].items():  # errors grow over a free run: above the one-step error
        assert err > learnt["model"][name]["best_val_rmse"], (name, err)
