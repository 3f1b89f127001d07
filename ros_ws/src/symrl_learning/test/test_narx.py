"""NARX layout and data-set building: lags never cross an episode boundary."""

import numpy as np
import pytest

from symrl_learning.core.narx import NarxError, NarxLayout, build_dataset, split_episodes


def stream(steps, rng):
    y = rng.normal(size=(len(steps), 1))
    u = rng.normal(size=len(steps))
    return np.array(steps), y, u


def test_rows_respect_resets_and_gaps():
    rng = np.random.default_rng(0)
    steps = list(range(6)) + list(range(5)) + [0, 1, 2, 3, 5, 6, 7, 8]  # reset, reset, gap at 4
    step, y, u = stream(steps, rng)
    eps = split_episodes(step, y, u, "bag.mcap /measurement")
    assert [len(e.y) for e in eps] == [6, 5, 4, 4]
    layout = NarxLayout(("alpha",), ny=2, nu=2)
    data = build_dataset(eps, layout)
    # Each episode of n samples gives n - 1 - first_row rows: 4 + 3 + 2 + 2.
    assert len(data) == 11
    # Every row, recomputed from its own episode alone, is what was built.
    for row in range(len(data)):
        ep = eps[data.episode[row]]
        k = data.k[row]
        assert k >= 1 and k + 1 < len(ep.y)
        np.testing.assert_array_equal(data.X[row], [ep.y[k, 0], ep.y[k - 1, 0], ep.u[k - 1], ep.u[k]])
        assert data.Y[row, 0] == ep.y[k + 1, 0]
    # u_k is the u_applied of sample k+1.
    assert eps[0].u[0] == u[1]


def test_layout_names_shift_and_dict_round_trip():
    layout = NarxLayout(("y1", "y2"), ny=2, nu=1)
    assert layout.regressors == ("y1[k]", "y1[k-1]", "y2[k]", "y2[k-1]")
    arm = NarxLayout(("alpha",), 2, 2)
    assert arm.regressors == ("alpha[k]", "alpha[k-1]", "u[k-1]")
    assert NarxLayout.from_dict(arm.to_dict(), complete=True) == arm
    with pytest.raises(NarxError, match="must be"):
        NarxLayout.from_dict({**arm.to_dict(), "regressors": ["alpha[k]"]})
    rng = np.random.default_rng(1)
    for lay in (layout, arm, NarxLayout(("a", "b"), 3, 3)):
        y = rng.normal(size=(10, len(lay.outputs)))
        u = rng.normal(size=9)
        k = 5
        shifted = lay.next_regressor(lay.regressor_at(y, u, k)[None], y[k + 1][None], np.array([u[k]]))
        np.testing.assert_array_equal(shifted[0], lay.regressor_at(y, u, k + 1))


def test_bad_data_is_refused_naming_the_source():
    rng = np.random.default_rng(2)
    step, y, u = stream(range(10), rng)
    y[6, 0] = np.nan
    eps = split_episodes(step, y, u, "run1.mcap /measurement")
    with pytest.raises(NarxError, match=r"run1.mcap /measurement steps 0..9: non-finite sample at step 6"):
        build_dataset(eps, NarxLayout(("alpha",), 2, 2))
    with pytest.raises(NarxError, match="layout expects 2"):
        build_dataset(split_episodes(*stream(range(5), rng), "b"), NarxLayout(("y1", "y2"), 2, 1))
    with pytest.raises(NarxError, match="3 NARX rows, at least 100 needed"):
        build_dataset(split_episodes(*stream(range(5), rng), "b"), NarxLayout(("a",), 2, 2), min_rows=100)
