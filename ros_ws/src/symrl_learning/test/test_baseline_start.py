"""The hopper's eq. (13) heuristic as a function of any layout's regressors (value.start baseline's controller)."""

import numpy as np
import pytest

from symrl_learning.core.narx import NarxLayout
from symrl_learning.core.window import RegressorWindow
from symrl_learning.pipeline.evaluation import HeuristicController, baseline_controller
from symrl_plants.heuristics import hopper_heuristic
from symrl_plants.specs import HOPPER


def test_eq13_reads_the_bodys_two_last_heights_by_name_in_any_layout():
    rng = np.random.default_rng(0)
    wide = NarxLayout(("y2", "y1"), 3, 2)  # the body's lags elsewhere than in the paper's layout
    xi = rng.normal(size=(50, wide.n_regressors))
    u = HeuristicController.on("hopper_eq13", wide)(xi)
    names = wide.regressors
    expect = hopper_heuristic(xi[:, names.index("y1[k]")], xi[:, names.index("y1[k-1]")])
    np.testing.assert_array_equal(u, expect)
    assert set(np.unique(u)) <= {-200.0, 0.0, 200.0} and len(np.unique(u)) > 1
    with pytest.raises(ValueError, match=r"needs \['y1\[k-1\]'\] among the regressors \['y1\[k\]', 'y2\[k\]'\]"):
        HeuristicController.on("hopper_eq13", NarxLayout(("y1", "y2"), 1, 1))


def test_the_controller_in_a_closed_loop_decides_as_on_its_regressors():
    ctrl = baseline_controller(HOPPER)  # the spec's baseline: eq. (13)
    window = RegressorWindow(ctrl.layout, 0, batch=2, start_at_rest=True)
    window.push(0, np.array([[1.0, 0.1], [1.0, 0.1]]), np.zeros(2))
    window.push(1, np.array([[1.1, 0.1], [0.9, 0.1]]), np.zeros(2))  # one rises, one falls
    np.testing.assert_array_equal(ctrl.decide(window).u, [200.0, -200.0])
