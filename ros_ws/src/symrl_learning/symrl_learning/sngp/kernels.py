"""Arithmetic whose result does not depend on the machine: every sum in an order written here.

Why: a genetic search turns a difference in the last bit into another model. numpy hands
matrix products, norms and least squares to BLAS and LAPACK, whose kernels are chosen at run
time for the CPU (OpenBLAS: Haswell, Sandybridge, SkylakeX, ...) and sum in their own order
(blocks, SIMD lanes, fused multiply-adds); and numpy picks its own SIMD code for sin and cos
(on AVX-512 machines not the C library's). Measured on one machine, one commit, one seed: a
default fit of 2 sin(x0) cos(x1) gave four different models under four OPENBLAS_CORETYPEs.

What is pinned here, all compiled with numba without fast-math (so no reassociation and no
contraction into fused multiply-adds: each lane below is summed strictly left to right, and
the vectoriser may only run independent lanes side by side, which changes no bit):
- ``dot``: four interleaved partial sums, element i into lane i mod 4 (the tail into lane 0),
  combined as (l0 + l1) + (l2 + l3); every product, norm and weighted mean of the search
  (feature pool, selection, least squares, RMSE) is built from it;
- ``orthonormal_columns`` (the fixed basis: classical Gram-Schmidt, twice), ``svd`` (one-sided
  Jacobi) and ``lstsq`` on it, in place of LAPACK's QR, SVD and gelsd;
- ``sin``, ``cos``, ``exp`` and ``log`` as ufuncs calling the C library (glibc), as the compiled programs of
  program.py do, so that the search, ``evaluate`` and the policy agree on every machine.

What is not: elementwise + - * / sqrt, comparisons (IEEE-exact everywhere), and numpy's
pairwise summation (``np.sum``/``np.mean``: a fixed order in numpy's own C code, for a given
numpy version and array layout). The C library's sin, cos, exp and log are the host's: glibc selects an
FMA build of them on CPUs that have FMA (every x86-64-v3 CPU); a CPU without FMA could differ.
Numba's optional Intel SVML would replace them in vectorised loops: it is switched off here
before numba loads (NUMBA_DISABLE_INTEL_SVML), and test_sngp_kernels.py fails if it is in use.
"""

from __future__ import annotations

import math
import os

os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")  # before numba's first import reads its config

import numba  # noqa: E402
import numpy as np  # noqa: E402

JACOBI_SWEEPS = 60  # one-sided Jacobi converges quadratically: a dozen sweeps suffice for ~20 columns
EPS = float(np.finfo(float).eps)


@numba.njit(cache=True, nogil=True)
def dot(a, b):
    """sum a_i b_i in the fixed order of the module docstring."""
    n = a.shape[0]
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    m = n - n % 4
    for i in range(0, m, 4):
        s0 += a[i] * b[i]
        s1 += a[i + 1] * b[i + 1]
        s2 += a[i + 2] * b[i + 2]
        s3 += a[i + 3] * b[i + 3]
    for i in range(m, n):
        s0 += a[i] * b[i]
    return (s0 + s1) + (s2 + s3)


@numba.njit(cache=True, nogil=True)
def _dot4(a, B, j, out):
    """out[r] = dot(a, B[j + r]) for r in 0..3, each summed exactly as ``dot`` (the same lanes in the same
    order): four rows at once only give the processor sixteen independent sums to overlap (1.6x on the
    feature pool's rows of 1267)."""
    n = a.shape[0]
    m = n - n % 4
    b0, b1, b2, b3 = B[j], B[j + 1], B[j + 2], B[j + 3]
    s00 = s01 = s02 = s03 = 0.0
    s10 = s11 = s12 = s13 = 0.0
    s20 = s21 = s22 = s23 = 0.0
    s30 = s31 = s32 = s33 = 0.0
    for i in range(0, m, 4):
        a0, a1, a2, a3 = a[i], a[i + 1], a[i + 2], a[i + 3]
        s00 += a0 * b0[i]
        s01 += a1 * b0[i + 1]
        s02 += a2 * b0[i + 2]
        s03 += a3 * b0[i + 3]
        s10 += a0 * b1[i]
        s11 += a1 * b1[i + 1]
        s12 += a2 * b1[i + 2]
        s13 += a3 * b1[i + 3]
        s20 += a0 * b2[i]
        s21 += a1 * b2[i + 1]
        s22 += a2 * b2[i + 2]
        s23 += a3 * b2[i + 3]
        s30 += a0 * b3[i]
        s31 += a1 * b3[i + 1]
        s32 += a2 * b3[i + 2]
        s33 += a3 * b3[i + 3]
    for i in range(m, n):
        s00 += a[i] * b0[i]
        s10 += a[i] * b1[i]
        s20 += a[i] * b2[i]
        s30 += a[i] * b3[i]
    out[0] = (s00 + s01) + (s02 + s03)
    out[1] = (s10 + s11) + (s12 + s13)
    out[2] = (s20 + s21) + (s22 + s23)
    out[3] = (s30 + s31) + (s32 + s33)


@numba.njit(cache=True, nogil=True)
def dot_rows(a, B, out):
    """out[j] = dot(a, B[j]) for every row j of B (B @ a), four rows at a time (``_dot4``)."""
    p = B.shape[0]
    q = p - p % 4
    four = np.empty(4)
    for j in range(0, q, 4):
        _dot4(a, B, j, four)
        for r in range(4):
            out[j + r] = four[r]
    for j in range(q, p):
        out[j] = dot(a, B[j])


@numba.njit(cache=True, nogil=True)
def rows_dot_rows(A, B, out):
    """out[i, j] = dot(A[i], B[j]) (A @ B.T)."""
    for i in range(A.shape[0]):
        dot_rows(A[i], B, out[i])


@numba.njit(cache=True, nogil=True)
def rows_dot(A, x):
    """[dot(A[i], x) for each row i] (A @ x)."""
    out = np.empty(A.shape[0])
    dot_rows(x, A, out)
    return out


@numba.njit(cache=True, nogil=True)
def combine(C, B):
    """out[i] = sum_j C[i, j] B[j], summed over j in order (C @ B)."""
    out = np.zeros((C.shape[0], B.shape[1]))
    for i in range(C.shape[0]):
        for j in range(C.shape[1]):
            c = C[i, j]
            for r in range(B.shape[1]):
                out[i, r] += c * B[j, r]
    return out


@numba.njit(cache=True, nogil=True)
def project_out(z, QT):
    """z minus its part in the span of the orthonormal rows of QT, in place (z: rows)."""
    C = np.empty((z.shape[0], QT.shape[0]))
    rows_dot_rows(z, QT, C)
    z -= combine(C, QT)


@numba.njit(cache=True, nogil=True)
def orthonormal_columns(M, rel_tol):
    """(Q rows, kept): an orthonormal basis (as rows) of M's columns taken in order, a column kept when
    what is left of it after the kept ones is over rel_tol of its norm (Gram-Schmidt, twice)."""
    n, m = M.shape
    QT = np.empty((m, n))
    kept = np.zeros(m, dtype=np.bool_)
    k = 0
    for j in range(m):
        v = np.ascontiguousarray(M[:, j]).copy()
        norm = math.sqrt(dot(v, v))
        if k:
            V = v.reshape(1, n)
            project_out(V, QT[:k])
            project_out(V, QT[:k])  # the second pass: orthogonal to working precision
        r = math.sqrt(dot(v, v))
        if norm > 0.0 and r > rel_tol * norm:
            QT[k] = v / r
            kept[j] = True
            k += 1
    return QT[:k].copy(), kept


@numba.njit(cache=True, nogil=True)
def svd(A):
    """(U, s, Vt) of A (n x p), thin: U n x p, s descending (zeros for a rank below p), Vt p x p.

    One-sided Jacobi (Hestenes): plane rotations of column pairs until every pair is orthogonal to
    working precision; the column norms are then the singular values. Chosen for being short, exactly
    ordered and accurate to a small relative error in every singular value."""
    n, p = A.shape
    W = np.ascontiguousarray(A.T).copy()  # columns as rows: contiguous for dot
    V = np.eye(p)
    for _ in range(JACOBI_SWEEPS):
        rotated = False
        for j in range(p - 1):
            for k in range(j + 1, p):
                alpha = dot(W[j], W[j])
                beta = dot(W[k], W[k])
                gamma = dot(W[j], W[k])
                if gamma == 0.0 or abs(gamma) <= EPS * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for r in range(n):
                    a, b = W[j, r], W[k, r]
                    W[j, r] = c * a - s * b
                    W[k, r] = s * a + c * b
                for r in range(p):
                    a, b = V[j, r], V[k, r]
                    V[j, r] = c * a - s * b
                    V[k, r] = s * a + c * b
        if not rotated:
            break
    sv = np.empty(p)
    for j in range(p):
        sv[j] = math.sqrt(dot(W[j], W[j]))
    order = np.argsort(-sv, kind="mergesort")  # stable: ties keep their column order
    U = np.zeros((n, p))
    s = np.empty(p)
    Vt = np.empty((p, p))
    for i in range(p):
        j = order[i]
        s[i] = sv[j]
        Vt[i] = V[j]
        if sv[j] > 0.0:
            for r in range(n):
                U[r, i] = W[j, r] / sv[j]
    return U, s, Vt


@numba.njit(cache=True, nogil=True)
def lstsq(A, y):
    """The minimum-norm least-squares solution of A x ~ y, singular values below eps * max(n, p) of the
    largest left out (numpy's lstsq with rcond=None)."""
    n, p = A.shape
    U, s, Vt = svd(A)
    x = np.zeros(p)
    if p == 0 or s[0] == 0.0:
        return x
    cut = EPS * max(n, p) * s[0]
    u = np.empty(n)
    for i in range(p):
        if s[i] <= cut:
            break
        for r in range(n):
            u[r] = U[r, i]
        c = dot(u, y) / s[i]
        for j in range(p):
            x[j] += c * Vt[i, j]
    return x


# The C library's functions as numpy ufuncs. ``.ufunc`` is the plain numpy ufunc of the compiled loop:
# the same bits as the numba DUFunc, without its dispatch (about 0.9 us a call here, on the policy's step
# and on every tree node the search evaluates).
@numba.njit(cache=True, nogil=True)
def lstsq_unit_columns(A, y):
    """lstsq of A x ~ y with A's columns scaled to unit norm first (all-zero columns left as they are), the
    solution scaled back: least squares on badly scaled regressors (a cubed angle beside a voltage)."""
    n, p = A.shape
    norms = np.empty(p)
    for j in range(p):
        c = np.ascontiguousarray(A[:, j])
        v = math.sqrt(dot(c, c))
        norms[j] = v if v > 0.0 else 1.0
    S = np.empty((n, p))
    for r in range(n):
        for j in range(p):
            S[r, j] = A[r, j] / norms[j]
    return lstsq(S, np.ascontiguousarray(y)) / norms


@numba.vectorize(["float64(float64)"], cache=True, nopython=True)
def sin(a):
    return math.sin(a)


@numba.vectorize(["float64(float64)"], cache=True, nopython=True)
def cos(a):
    return math.cos(a)


@numba.vectorize(["float64(float64)"], cache=True, nopython=True)
def exp(a):
    return math.exp(a)  # inf past about 709.78, as C's exp (numba raises no OverflowError)


@numba.vectorize(["float64(float64)"], cache=True, nopython=True)
def log(a):
    return math.log(a) if a > 0.0 else (-math.inf if a == 0.0 else math.nan)  # as C's log


sin, cos, exp, log = sin.ufunc, cos.ufunc, exp.ufunc, log.ufunc


def svml_in_use() -> bool:
    """Whether numba would vectorise sin/cos with Intel SVML (then they are not the C library's)."""
    return bool(getattr(numba.config, "USING_SVML", False))
