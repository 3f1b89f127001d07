"""The hopper end to end: record the paper's protocol over ROS, learn, and the policy node must keep it hopping
and collect more reward than the paper's eq. (13) heuristic.

plant_sim (hopper, lockstep), the excitation node and a recorder make the bag
(15 000 samples); ``learn`` at the hopper's ``story`` preset with seed 0; then
the policy node drives plant_sim over ROS in lockstep from the paper's two
starts (the default state and a ground contact) for 10 s each.

The ``story`` preset goes beyond the paper (docs/design/value-iteration.md).
Its process model is fitted by least squares (degree 3, the foot's floor as a
clip, ny 2 and nu 2: the contact preset's choices, docs/design/model-learners.md, "Outputs
with a bound"), a fit with no search in it, so the model does not depend on the CPU
beyond rounding (y1 1.66e-9, y2 6.69e-8). Its V-functions start from the
heuristic (``value.start: baseline``): each of 48 runs fits V to eq. (13)'s
discounted returns on the model, and selection takes the greedy policy that
collects the most over the judge's 10 s on the model from both starts.

Until 2026-12-20 the story ran the paper's value iteration from V_0 = 0 (8 runs
of 100 iterations): every seed of 0 to 8 kept hopping, but only seed 3's policy
collected more than the heuristic from both starts; and before 2026-12-18 it
used SNGP's model at a small budget, whose foot fit moved 10x with the CPU
(the policy then hopped from neither start). At the ``story`` preset, on the
story's bag on an AMD EPYC on 2026-12-20, seeds 0 to 8 all beat the heuristic
from both starts (docs/benchmarks/hopper.md). The outcome is still fixed by the code and the CPU
(lockstep bag, seeded learner): the V fits are SNGP searches.
"""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from symrl_common.processes import executable
from symrl_learning.io.bags import read_measurements
from symrl_plants.specs import HOPPER

# The story's fixture records 15000 lockstep samples, learns at the story preset and drives the policy node over
# ROS: about 3 minutes on a quiet machine; the suite's 300 s per test is too tight for it.
pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(900)]

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "ros_ws" / "src" / "symrl_learning" / "config"


@pytest.fixture(scope="module")
def hopper_story(ros_domain_module, tmp_path_factory):
    from symrl_learning.cli.evaluate import evaluate
    from symrl_learning.core.criterion import Criterion
    from symrl_learning.pipeline.collect import collect

    out = tmp_path_factory.mktemp("hopper")
    bag = collect(out, "hopper", CONFIG / "protocol_hopper.yaml", "hopper_paper", seed=0)
    res = subprocess.run([executable("symrl_learning", "learn"), str(bag), "--config", str(CONFIG / "learn_hopper.yaml"), "--preset", "story",
                          "--seed", "0", "--jobs", "2", "--out", str(out / "learn")],
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    results = evaluate(out / "learn" / "policy.json", "hopper", "ros", Criterion(duration_s=10.0),
                       out=out / "evaluate").results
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


def test_the_policy_collects_more_than_the_heuristic_from_both_starts(hopper_story):
    out, _, results = hopper_story
    learnt = json.loads((out / "learn" / "report" / "summary.json").read_text())
    heuristic = [r["baseline_reward"] for r in learnt["physical_check"]]  # eq. (13) on the physical model
    over_ros = [r.cumulative_reward for r in results]
    assert all(p > h for p, h in zip(over_ros, heuristic)), (over_ros, heuristic)
    # Lockstep: the run over ROS is the pure engine's.
    np.testing.assert_allclose(over_ros, [r["cumulative_reward"] for r in learnt["physical_check"]], rtol=1e-9)


def test_the_free_run_error_is_measured_on_the_rows_before_subsampling(hopper_story):
    out, _, _ = hopper_story
    learnt = json.loads((out / "learn" / "report" / "summary.json").read_text())
    # 3000 of 15000 rows are fitted: free runs of 500 steps (1 s) exist only among the rows before
    # the subsample, which is where they are taken.
    one_s = learnt["multistep"]["1s"]
    assert one_s["horizon"] == 500 and one_s["windows"] > 100
    for name, err in one_s["rmse"].items():  # errors grow over a free run: above the one-step error
        assert err > learnt["model"][name]["best_val_rmse"], (name, err)
