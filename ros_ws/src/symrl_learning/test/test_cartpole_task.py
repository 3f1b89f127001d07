"""The cart-pole task's parts that are not learning: the criterion over several outputs (the pole near
upright, the cart on its track), and the sampling-MPC reference on the true dynamics."""

from pathlib import Path

import numpy as np
import pytest

from symrl_learning.core.criterion import Criterion
from symrl_learning.core.policy import GreedyPolicy
from symrl_learning.core.rollout import Rollout, rewards_along
from symrl_learning.core.sampling_mpc import SamplingMpc, run_mpc
from symrl_learning.io.learn_config import load_config
from symrl_learning.pipeline.evaluation import judge
from symrl_plants.specs import CARTPOLE, make_plant

CONFIG = Path(__file__).resolve().parents[1] / "config"


def record(x, theta, ts=0.05):
    """A closed-loop record of runs with these x and theta rows (runs, samples)."""
    y = np.stack([np.atleast_2d(x), np.atleast_2d(theta)], axis=-1)
    n = y.shape[1] - 1
    return Rollout(np.arange(n + 1) * ts, y, np.zeros((len(y), n)), None, np.zeros((len(y), n), dtype=bool))


def test_a_run_that_reaches_an_end_stop_fails_though_the_pole_is_upright():
    cfg = load_config(CONFIG / "learn_cartpole.yaml")
    policy = GreedyPolicy(cfg.layout, None, None, cfg.actions, cfg.reward.bind(cfg.layout), 0.99)
    n = 201
    theta = np.full(n, np.pi)
    theta[:40] = np.linspace(0.0, np.pi, 40)  # up within 2 s
    x_ok = np.linspace(0.0, 1.2, n)
    x_stop = np.minimum(np.linspace(0.0, 3.0, n), 1.5)  # rides into the stop at 1.5 m
    run = record(np.stack([x_ok, x_stop, x_ok]), np.stack([theta, theta, theta + 2 * np.pi]))
    criterion = Criterion(duration_s=10.0, tolerance=0.2, reach_within_s=4.0)  # the spec adds the stops
    results = judge(make_plant("cartpole"), policy, [[0.0] * 4] * 3, run, criterion)
    assert [r.reached for r in results] == [True, False, True]  # 3 pi is the upright too
    # A criterion of one's own (a plant without a spec) keeps the cart inside what it names.
    narrow = Criterion(duration_s=10.0, tolerance=0.2, reach_within_s=4.0, keep_within=(("x", -1.0, 1.0),))
    assert narrow.inside(("x", "theta"), run.y).tolist() == [False, False, False]
    assert narrow.with_limits(CARTPOLE.output_limits).keep_within == (("x", -1.0, 1.0), ("x", -1.5, 1.5))
    assert narrow.with_limits(narrow.keep_within) is narrow


def test_the_sampling_mpc_on_the_true_model_swings_the_pole_up_and_keeps_the_cart_on_the_track():
    cfg = load_config(CONFIG / "learn_cartpole.yaml")
    plant = make_plant("cartpole")
    starts = CARTPOLE.starts[:2]
    runs = run_mpc(plant, cfg.reward.bind(cfg.layout), cfg.layout, cfg.actions, starts, 100,
                   SamplingMpc(horizon=20, n_mutations=64, n_random=64, planner_substeps=2))
    err = cfg.reward.error(runs.y[:, :, 1])
    assert np.all(np.abs(err[:, -20:]) < 0.3)  # upright over the last second of 5 s
    assert np.all(np.abs(runs.y[:, :, 0]) < 1.5)
    assert set(np.unique(runs.u)) <= set(cfg.actions)  # the task's action set, nothing between
    # Its return is what the evaluation would sum on these runs, and it beats doing nothing by far.
    idle = np.array([plant.simulate(s, np.zeros(100)) for s in starts])
    idle_return = rewards_along(cfg.reward.bind(cfg.layout), cfg.layout, idle[:, :, [0, 2]], np.zeros((2, 100)))
    assert runs.mean_return > 0.2 * idle_return.sum(axis=1).mean()
    np.testing.assert_array_equal(runs.states[:, 0], np.array(starts))


@pytest.mark.parametrize("settings", [dict(horizon=0), dict(n_random=0), dict(mutate=1.5), dict(hold=0)])
def test_bad_mpc_settings_are_refused(settings):
    with pytest.raises(ValueError, match="sampling MPC"):
        SamplingMpc(**settings)
