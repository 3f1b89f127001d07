"""A learnt swing-up policy (data/swingup/: the arm, [-3, 3] V, to the upright) on the arm: the pure engine from
the 16 paper starts against the dynamic-programming optimum, and the policy node over ROS against a lockstep
plant_sim, which must give the pure engine's runs exactly. Angles wrap (pi and 3 pi are the same upright), V sees
the angle through its period, and the controller decides from the first sample of a start at rest."""

import math
from pathlib import Path

import numpy as np

from symrl_learning.cli.evaluate import evaluate
from symrl_learning.core.criterion import Criterion
from symrl_learning.core.optimal import Grid, GridOptimum
from symrl_learning.io.policy_file import load_policy
from symrl_plants.specs import ARM, make_plant

POLICY = Path(__file__).resolve().parent / "data" / "swingup" / "policy.json"
SECONDS = 10.0  # learn_arm_swingup.yaml's physical check: up within 10 s, then within 0.1 rad to the end
CRITERION = Criterion(duration_s=SECONDS, reach_within_s=SECONDS, start_at_rest=True)


def test_the_swing_up_policy_reaches_every_start_near_the_optimum_return(tmp_path):
    done = evaluate(POLICY, "arm", "pure", CRITERION, out=tmp_path)
    results, runs = done.results, done.run
    assert [r.reached for r in results] == [True] * 16, [(r.initial_state[0], r.settle_time) for r in results]
    up = np.abs(np.angle(np.exp(1j * (runs.y[:, -20:, 0] - math.pi))))  # the last second, wrapped to the upright
    assert up.max() < 0.1
    loaded = load_policy(POLICY)
    optimum = GridOptimum(make_plant("arm"), loaded.policy.reward.spec, loaded.policy.actions,
                          int(round(SECONDS / ARM.ts)), Grid(180, 121)).runs(ARM.starts)
    ratio = np.mean([r.cumulative_reward for r in results]) / optimum.mean_return
    assert 1.0 <= ratio <= 1.25  # measured 1.14x; the optimum is a bound up to its grid (-23.00 here)


def test_the_policy_node_swings_the_arm_up_over_ros_as_the_pure_engine_does(ros_domain, tmp_path):
    starts = [[0.0, 0.0], [math.pi / 2, 0.0], [3.926990816987241, 0.0]]  # hanging, level, past the top
    done = evaluate(POLICY, "arm", "ros", CRITERION, out=tmp_path / "ros", starts=starts)
    results, runs = done.results, done.run
    assert all(r.reached for r in results), [(r.initial_state[0], r.settle_time) for r in results]
    pure = evaluate(POLICY, "arm", "pure", CRITERION, out=tmp_path / "pure", starts=starts).run
    np.testing.assert_array_equal(runs.y, pure.y)
    np.testing.assert_array_equal(runs.u, pure.u)
