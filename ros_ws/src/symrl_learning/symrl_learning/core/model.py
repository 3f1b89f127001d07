"""The symbolic process model (eq. 2 of the paper): one expression per output. No ROS.

    y_{k+1} = f(xi_k, u_k), with f = [f_y1, f_y2, ...] over the layout's columns

Each output's expression is a fitted symbolic expression (sngp.model's
SymbolicExpression, what SNGPRegressor.fit extracts and the model file holds);
``predict`` stacks them in the layout's output order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from symrl_learning.core.narx import NarxLayout
from symrl_learning.sngp.model import SymbolicExpression


@dataclass
class SymbolicModel:
    """One symbolic expression per output over the layout's columns."""

    layout: NarxLayout
    models: dict[str, SymbolicExpression]
    metrics: dict[str, dict] = field(default_factory=dict)  # per output: val_rmse, train_rmse, run_rmses
    provenance: dict = field(default_factory=dict)

    def __post_init__(self):
        if set(self.models) != set(self.layout.outputs):
            raise ValueError(f"models for {sorted(self.models)} but outputs {list(self.layout.outputs)}")

    def predict(self, X) -> np.ndarray:
        """Next outputs, (n, n_outputs) in layout.outputs order, from rows [xi_k, u_k]."""
        X = np.asarray(X, dtype=float)
        if X.ndim == 1:
            X = X[None, :]
        return np.column_stack([self.models[o].predict(X) for o in self.layout.outputs])


def free_run(model: SymbolicModel, y_true: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The model simulated open loop under inputs u (N,), from the first samples of y_true (N+1, n_out).

    Each prediction feeds the next regressor (multi-step, not one-step ahead);
    a non-finite prediction is kept as NaN.
    """
    lay = model.layout
    ys = [np.asarray(y_true[k], dtype=float) for k in range(lay.first_row + 1)]
    u = np.asarray(u, dtype=float)
    for k in range(lay.first_row, len(u)):
        xi = lay.regressor_at(np.array(ys), u, k)
        y = model.predict(np.r_[xi, u[k]][None])[0]
        ys.append(y if np.all(np.isfinite(y)) else np.full_like(y, np.nan))
    return np.array(ys)


def multistep_rmse(model: SymbolicModel, data, starts, horizon: int) -> dict:
    """Free-run (simulation) error over ``horizon`` steps from the rows ``starts`` of ``data`` (a NarxData).

    From each start row's measured regressor, the model is stepped under the
    recorded inputs, each prediction feeding the next regressor, and compared
    with the recorded outputs. Only starts with ``horizon`` consecutive rows of
    one episode after them count. Returns per output the RMSE over every
    predicted step of every window ("rmse"), the number of windows, and how
    many of them diverged (a non-finite prediction; those are left out of the RMSE).
    """
    lay = model.layout
    starts = np.asarray(starts, dtype=np.int64)
    last = starts + horizon - 1
    ok = last < len(data)
    a, b = starts[ok], last[ok]
    ok[ok] = (data.episode[b] == data.episode[a]) & (data.k[b] - data.k[a] == horizon - 1)
    starts = starts[ok]
    out = {"horizon": int(horizon), "windows": int(len(starts)), "diverged": 0,
           "rmse": {o: None for o in lay.outputs}}
    if len(starts) == 0:
        return out
    xi = data.X[starts, :-1].copy()
    sq = np.zeros((len(starts), len(lay.outputs)))
    finite = np.ones(len(starts), dtype=bool)
    for h in range(horizon):
        rows = starts + h
        u = data.X[rows, -1]
        with np.errstate(all="ignore"):
            y = model.predict(np.column_stack([xi, u]))
            finite &= np.all(np.isfinite(y), axis=1)
            sq += np.where(finite[:, None], (y - data.Y[rows]) ** 2, 0.0)
        xi = lay.next_regressor(np.where(finite[:, None], xi, 0.0), np.where(finite[:, None], y, 0.0), u)
    out["diverged"] = int((~finite).sum())
    if finite.any():
        n = finite.sum() * horizon
        out["rmse"] = {o: float(np.sqrt(sq[finite, i].sum() / n)) for i, o in enumerate(lay.outputs)}
    return out
