"""The optimum of a task by dynamic programming on the arm's true state: the same step as the simulator,
and a policy that swings the weak arm up from every paper start, with a return the grid's estimate agrees with."""

import math

import numpy as np
import pytest

from symrl_learning.core.optimal import Grid, GridOptimum, vector_step
from symrl_learning.core.reward import QuadraticReward, Term, wrap
from symrl_plants.specs import ARM, make_plant

SWINGUP = QuadraticReward((Term("error", 1.0, "alpha", math.pi),), "current", ("alpha",))
WEAK = np.arange(-3.0, 3.01, 1.0)  # 3 V: 0.0169 N m against m g l = 0.0227 N m


def test_the_grid_steps_as_the_simulator_does():
    plant = make_plant("arm")
    rng = np.random.default_rng(0)
    x = np.column_stack([rng.uniform(-4, 4, 20), rng.uniform(-20, 20, 20)])
    u = rng.uniform(-6, 6, 20)  # beyond the limits too: both saturate
    one_by_one = np.array([plant.step(row, v) for row, v in zip(x, u)])
    np.testing.assert_allclose(vector_step(plant, x.T, u).T, one_by_one, rtol=1e-12, atol=1e-12)


def test_the_optimal_policy_swings_the_weak_arm_up_from_every_start():
    optimum = GridOptimum(make_plant("arm"), SWINGUP, WEAK, 200, Grid(180, 121))
    runs = optimum.runs(ARM.starts)
    err = np.abs(wrap(runs.states[:, :, 0] - math.pi))
    assert np.all(err[:, 40:] < 0.1)  # up within 2 s and held, from all 16
    assert np.any(np.abs(runs.u) == 3) and np.all(np.abs(runs.u) <= 3)
    # The returns the exact plant gave are what the grid predicted, to a few per cent.
    assert runs.mean_return == pytest.approx(float(np.mean(runs.bound)), rel=0.1)
    # Measured: -23.0 on this grid and on grids 2x and 4x finer (-22.98, -22.97).
    assert -25.0 < runs.mean_return < -21.0
    # A controller that must wait a sample before its first decision (symrl's window) can do less.
    waiting = optimum.runs(ARM.starts, wait=1)
    assert np.all(waiting.u[:, 0] == 0.0) and waiting.mean_return < runs.mean_return - 1.0
    assert np.all(np.abs(wrap(waiting.states[:, 40:, 0] - math.pi)) < 0.1)


def test_a_reward_the_state_cannot_give_is_refused():
    diff = QuadraticReward((Term("error", 1.0, "alpha", math.pi), Term("difference", 1.0, "alpha")), "current",
                           ("alpha",))
    with pytest.raises(ValueError, match="difference term"):
        GridOptimum(make_plant("arm"), diff, WEAK, 10, Grid(8, 5))
    with pytest.raises(ValueError, match="must wrap it"):
        GridOptimum(make_plant("arm"), QuadraticReward(SWINGUP.terms), WEAK, 10, Grid(8, 5))
    with pytest.raises(ValueError, match="state \\(angle, velocity\\)"):
        GridOptimum(make_plant("hopper"), SWINGUP, WEAK, 10, Grid(8, 5))
