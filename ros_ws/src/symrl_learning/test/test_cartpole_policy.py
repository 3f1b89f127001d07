"""A learnt cart-pole policy (data/cartpole/: learn_cartpole.yaml at the demo preset, learning seed 0, from
protocol_cartpole.yaml's bag): two outputs over ROS. The policy node against a lockstep plant_sim must give the
pure engine's runs exactly, and the runs show what the policy does today (docs/design/cartpole.md): it swings
the pole up to the upright from hanging, and does not yet keep it there for the criterion's 10 s."""

from pathlib import Path

import numpy as np

from symrl_learning.cli.evaluate import evaluate
from symrl_learning.io.learn_config import load_config
from symrl_plants.specs import CARTPOLE

POLICY = Path(__file__).resolve().parent / "data" / "cartpole" / "policy.json"
CONFIG = Path(__file__).resolve().parents[1] / "config" / "learn_cartpole.yaml"
CRITERION = load_config(CONFIG).criterion  # up within 4 s, then within 0.2 rad to 10 s, off the end stops


def upright_error(y):
    return np.abs(np.angle(np.exp(1j * (y[:, :, 1] - np.pi))))


def test_the_policy_node_runs_the_cart_pole_over_ros_as_the_pure_engine_does(ros_domain, tmp_path):
    starts = [list(s) for s in CARTPOLE.starts[:2]]
    done = evaluate(POLICY, "cartpole", "ros", CRITERION, out=tmp_path / "ros", starts=starts)
    pure = evaluate(POLICY, "cartpole", "pure", CRITERION, out=tmp_path / "pure", starts=starts)
    np.testing.assert_array_equal(done.run.y, pure.run.y)
    np.testing.assert_array_equal(done.run.u, pure.run.u)
    assert [r.reached for r in done.results] == [r.reached for r in pure.results]


def test_the_learnt_policy_swings_the_pole_up_from_hanging():
    starts = [list(s) for s in CARTPOLE.starts[:8]]
    done = evaluate(POLICY, "cartpole", "pure", CRITERION, starts=starts)
    err = upright_error(done.run.y)
    assert np.all(err[:, :40].min(axis=1) < 0.2)  # every start has the pole upright within 2 s (within 0.5 rad after 1.1-1.6 s)
    # ... and none keeps it there to the end off the end stops, the criterion (a figure to raise, not a goal).
    assert sum(r.reached for r in done.results) == 0
