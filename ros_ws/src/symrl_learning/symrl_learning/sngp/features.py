"""The linear top of an SNGP model: bias + fixed linear terms + up to n_f features.

The model is y ~ bias + sum_j c_j x_j (the identity nodes, always in when
``linear_terms``) + sum_i w_i h_i over at most n_f head-node outputs h_i,
weighted least squares. The features are chosen from the head pool by greedy
forward selection (each step adds the head that most reduces the residual).

Why the fixed terms are projected out first: by Frisch-Waugh-Lovell, least
squares with the fixed terms forced in equals least squares of the target
residual on the head outputs' residuals, both taken orthogonal to the fixed
span. Doing that projection once, exactly (Gram-Schmidt twice), removes the worst
ill-conditioning of NARX data (y_k and y_{k-1} are nearly collinear) before
any normal equation is formed. What remains is a small Gram matrix G of the
projected head outputs, updated row by row when a mutation changes a head:
a generation costs O(changed heads * pool * n) plus an O(n_f^2 * pool)
selection, never a fresh least-squares solve on n rows.

Numerical guards: a head whose output is huge or tiny, or lies (to 1e-10 relative)
in the fixed span, or is (to ``tol``) a combination of already selected
features, is never selected, so no feature enters with an absurd weight.

The pool's update and the selection run compiled (numba), every sum in kernels.py's fixed order:
they are what the search decides on, so they must give the same bits on every machine, and they
were half of a fit's time as numpy and BLAS calls.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from . import kernels

# A head output whose RMS on the training rows is outside [FEATURE_MIN_RMS, FEATURE_MAX_RMS]
# would need an absurd weight (and its Gram entries could under- or overflow): never a feature.
FEATURE_MAX_RMS = 1e15
FEATURE_MIN_RMS = 1e-60
SPAN_TOL = 1e-20  # squared norm ratio below which a column lies in the fixed span
DEFAULT_TOL = 1e-10  # relative residual variance a candidate must keep to be selected
DEFAULT_MIN_GAIN = 1e-12  # a feature must remove this share of the target's variance (after the fixed terms)


def normalized_weights(n: int, sample_weight) -> np.ndarray:
    """Weights >= 0 summing to 1 (uniform when None); ValueError if unusable."""
    if sample_weight is None:
        return np.full(n, 1.0 / n)
    w = np.asarray(sample_weight, dtype=float)
    if w.ndim != 1:
        raise ValueError(f"sample_weight must be 1-D, got shape {w.shape}")
    if w.shape[0] != n:
        raise ValueError(f"sample_weight has {w.shape[0]} entries for {n} rows")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError("sample_weight must be finite and >= 0")
    total = w.sum()
    if not total > 0:
        raise ValueError("sample_weight must not be all zero (its sum must be positive)")
    return w / total


def fixed_basis(X: np.ndarray, w: np.ndarray, linear_terms: bool) -> tuple[np.ndarray, list[int]]:
    """Orthonormal basis (m x n, as rows) of sqrt(w) * [1, X columns], and which X columns it spans.

    Columns that add nothing (constant, or collinear with earlier ones) are left out.
    """
    sw = np.sqrt(w)
    cols = [sw]
    if linear_terms:
        cols += [sw * X[:, j] for j in range(X.shape[1])]
    QT, kept = kernels.orthonormal_columns(np.column_stack(cols), 1e-9)
    if not kept[0]:  # all weight on... impossible unless w == 0; guard anyway
        raise ValueError("sample_weight leaves no row to fit")
    return QT, [k - 1 for k in range(1, len(kept)) if kept[k]]


@numba.njit(cache=True, nogil=True)
def _update(idx, raw, QT, Z, G, b, ok, yp, span_tol, max_sq, min_sq):
    """Pool slots idx now hold the rows of raw (sqrt(w) * head outputs): their projections, Gram rows, b."""
    z = raw.copy()
    # One projection suffices here (y was projected twice): what is left in
    # the fixed span is orthogonal to the projected target.
    kernels.project_out(z, QT)
    for i in range(z.shape[0]):
        zz = kernels.dot(z[i], z[i])
        rr = kernels.dot(raw[i], raw[i])
        good = zz > span_tol * rr and rr <= max_sq and rr >= min_sq
        if not good:
            z[i, :] = 0.0
        Z[idx[i]] = z[i]
        ok[idx[i]] = good
    row = np.empty(Z.shape[0])
    for i in range(z.shape[0]):
        s = idx[i]
        kernels.dot_rows(z[i], Z, row)
        for j in range(Z.shape[0]):
            G[s, j] = row[j]
            G[j, s] = row[j]
        b[s] = kernels.dot(z[i], yp)


@numba.njit(cache=True, nogil=True)
def _select(G, A, b, ok, yy, tol, min_gain, n_features):
    """FeaturePool.select's loop, compiled: (rss, chosen slots)."""
    p = G.shape[0]
    den = np.empty(p)
    floor = np.empty(p)
    for i in range(p):
        d = G[i, i]
        den[i] = d if (ok[i] and d > 0.0) else np.inf
        floor[i] = tol * d
    proj = b.copy()
    score = np.empty(p)
    rss = yy
    least = min_gain * yy
    chosen = np.empty(n_features, dtype=np.int64)
    k = 0
    while k < n_features:
        for i in range(p):
            score[i] = proj[i] * proj[i] / den[i]
        c = np.argmax(score)
        if not score[c] > least:  # nothing worth a feature (also stops on a perfect fit)
            break
        if den[c] <= floor[c]:  # numerically dependent on the chosen ones: out for good
            den[c] = np.inf
            continue
        ld = math.sqrt(den[c])
        for j in range(p):
            t = 0.0
            for i in range(k):
                t += A[i, c] * A[i, j]
            A[k, j] = (G[c, j] - t) / ld
        r_new = proj[c] / ld
        rss -= r_new * r_new
        for j in range(p):
            a = A[k, j]
            proj[j] -= a * r_new
            d = den[j] - a * a
            den[j] = d if d >= floor[j] else floor[j]  # keeps den > 0: no 0/0 in the scores
        den[c] = np.inf
        chosen[k] = c
        k += 1
    return max(rss, 0.0), chosen[:k]


class FeaturePool:
    """Projected head outputs, their Gram matrix, and greedy feature selection."""

    def __init__(self, X, y, w, n_pool: int, n_features: int, linear_terms: bool, tol: float = DEFAULT_TOL,
                 min_gain: float = DEFAULT_MIN_GAIN):
        self.n = X.shape[0]
        self.w = w
        self.sw = np.sqrt(w)
        self.QT, self.linear_used = fixed_basis(X, w, linear_terms)
        self.n_pool = n_pool
        self.n_features = n_features
        self.tol = tol
        self.min_gain = min_gain
        self.Z = np.zeros((n_pool, self.n))
        self.G = np.zeros((n_pool, n_pool))
        self.ok = np.zeros(n_pool, dtype=bool)
        self.b = np.zeros(n_pool)
        self._A = np.zeros((max(n_features, 1), n_pool))
        self._buf = np.empty((n_pool, self.n))
        self.set_target(y)

    def set_target(self, y: np.ndarray):
        """A new target on the same rows and weights (the Gram matrix stays)."""
        yp = (self.sw * np.asarray(y, dtype=float)).reshape(1, -1)
        kernels.project_out(yp, self.QT)
        kernels.project_out(yp, self.QT)  # twice: orthogonal to the fixed span to working precision
        self.yp = yp[0]
        self.yy = kernels.dot(self.yp, self.yp)
        self.b = kernels.rows_dot(self.Z, self.yp)

    def copy(self) -> "FeaturePool":
        new = object.__new__(FeaturePool)
        new.__dict__.update(self.__dict__)
        new.Z = self.Z.copy()
        new.G = self.G.copy()
        new.ok = self.ok.copy()
        new.b = self.b.copy()
        new._A = self._A.copy()
        new._buf = np.empty_like(self._buf)
        return new

    # --------------------------------------------------------- updating

    def save(self, idx: list[int]):
        return idx, self.Z[idx], self.G[idx], self.b[idx], self.ok[idx]  # fancy indexing copies

    def restore(self, saved):
        idx, Z, G, b, ok = saved
        self.Z[idx] = Z
        self.G[idx, :] = G
        self.G[:, idx] = G.T
        self.b[idx] = b
        self.ok[idx] = ok

    def update(self, idx: list[int], values: list[np.ndarray]):
        """Head pool slots ``idx`` now hold ``values`` (outputs on the training rows)."""
        raw = self._buf[: len(idx)]
        for r, v in zip(raw, values):
            np.multiply(v, self.sw, out=r)
        _update(np.asarray(idx, dtype=np.int64), raw, self.QT, self.Z, self.G, self.b, self.ok, self.yp, SPAN_TOL,
                FEATURE_MAX_RMS**2, FEATURE_MIN_RMS**2)

    def update_all(self, values: list[np.ndarray]):
        self.update(list(range(self.n_pool)), values)

    # -------------------------------------------------------- selecting

    def select(self) -> tuple[float, list[int]]:
        """Greedy forward selection: (residual mean square, chosen pool slots in order).

        Each step adds the slot with the largest drop in residual (if that drop
        is over ``min_gain`` of the target's variance), computed from
        the Gram matrix by the Cholesky recursion (A = L^-1 G[chosen, :]). A
        slot whose residual variance falls to ``tol`` of its own variance is a
        combination of chosen ones and is never picked.
        """
        rss, chosen = _select(self.G, self._A, self.b, self.ok, self.yy, self.tol, self.min_gain, self.n_features)
        return float(rss), chosen.tolist()
