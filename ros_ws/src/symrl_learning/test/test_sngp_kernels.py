"""kernels.py: the fixed-order arithmetic the search decides on. Each kernel is compared bit for bit with the
order its docstring promises, written out in plain Python floats (IEEE doubles, no fused multiply-add), and
the linear algebra with numpy's LAPACK to rounding."""

import math

import numpy as np
import pytest

from symrl_learning.sngp import kernels
from symrl_learning.sngp.functions import EXP_MAX, FUNCTIONS, LIMIT
from symrl_learning.sngp.population import _transformed_output


def dot_in_documented_order(a, b):
    lanes = [0.0, 0.0, 0.0, 0.0]
    m = len(a) - len(a) % 4
    for i in range(m):
        lanes[i % 4] += float(a[i]) * float(b[i])
    for i in range(m, len(a)):
        lanes[0] += float(a[i]) * float(b[i])
    return (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])


@pytest.mark.parametrize("n", [0, 1, 3, 4, 5, 8, 37, 1001])
def test_dot_sums_in_its_documented_order_bit_for_bit(n):
    rng = np.random.default_rng(n)
    # Magnitudes spread over 1e-8..1e8: any other order or a fused multiply-add shows in the last bits.
    a = rng.standard_normal(n) * 10.0 ** rng.uniform(-8, 8, n)
    b = rng.standard_normal(n)
    assert kernels.dot(a, b) == dot_in_documented_order(a, b)


def test_matrix_kernels_are_their_dots_and_sums_in_order():
    rng = np.random.default_rng(1)
    # 7 rows of B and 9 of A: the four-row blocks of dot_rows and the rows left over.
    A, B, C = rng.standard_normal((9, 51)), rng.standard_normal((7, 51)), rng.standard_normal((3, 7))
    out = np.empty((9, 7))
    kernels.rows_dot_rows(A, B, out)
    assert all(out[i, j] == dot_in_documented_order(A[i], B[j]) for i in range(9) for j in range(7))
    assert list(kernels.rows_dot(A, B[0])) == [dot_in_documented_order(r, B[0]) for r in A]
    combined = kernels.combine(C, B)
    for i in range(3):
        expect = np.zeros(51)
        for j in range(7):
            expect = expect + C[i, j] * B[j]
        assert np.array_equal(combined[i], expect)


def test_orthonormal_columns_spans_in_order_and_leaves_out_dependent_ones():
    rng = np.random.default_rng(2)
    x = rng.standard_normal((200, 3))
    M = np.column_stack([np.ones(200), x[:, 0], 2 * x[:, 0] - 1, x[:, 1], np.zeros(200), x[:, 2]])
    QT, kept = kernels.orthonormal_columns(M, 1e-9)
    assert list(kept) == [True, True, False, True, False, True]
    np.testing.assert_allclose(QT @ QT.T, np.eye(4), atol=1e-14)
    # Every column of M lies in the span.
    np.testing.assert_allclose(QT.T @ (QT @ M), M, atol=1e-12)


@pytest.mark.parametrize("shape", [(300, 6), (50, 1), (8, 8), (5, 9)])
def test_svd_agrees_with_lapack(shape):
    rng = np.random.default_rng(sum(shape))
    A = rng.standard_normal(shape) @ np.diag(10.0 ** np.linspace(0, -6, shape[1]))
    U, s, Vt = kernels.svd(A)
    assert np.all(np.diff(s) <= 0)
    expect = np.linalg.svd(A, compute_uv=False)
    np.testing.assert_allclose(s[: len(expect)], expect, rtol=1e-12, atol=1e-14 * expect[0])
    np.testing.assert_allclose((U * s) @ Vt, A, atol=1e-13 * expect[0])
    np.testing.assert_allclose(Vt @ Vt.T, np.eye(shape[1]), atol=1e-13)


def test_lstsq_is_numpy_s_minimum_norm_solution_also_when_rank_deficient():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((120, 5))
    y = rng.standard_normal(120)
    np.testing.assert_allclose(kernels.lstsq(A, y), np.linalg.lstsq(A, y, rcond=None)[0], rtol=1e-12)
    dependent = np.column_stack([A, A[:, 0] - 3 * A[:, 2]])
    np.testing.assert_allclose(kernels.lstsq(dependent, y), np.linalg.lstsq(dependent, y, rcond=None)[0],
                               rtol=1e-9, atol=1e-12)
    assert np.array_equal(kernels.lstsq(np.zeros((4, 2)), np.ones(4)), np.zeros(2))


def test_sin_and_cos_are_the_c_library_s_and_numba_vectorises_them_without_svml():
    x = np.random.default_rng(4).uniform(-1e4, 1e4, 5000)
    assert [float(v) for v in kernels.sin(x)] == [math.sin(v) for v in x]
    assert [float(v) for v in kernels.cos(x)] == [math.cos(v) for v in x]
    assert not kernels.svml_in_use()


def test_lstsq_unit_columns_solves_badly_scaled_columns_and_leaves_zero_ones_at_zero():
    rng = np.random.default_rng(5)
    A = rng.standard_normal((200, 3)) * np.array([1e-3, 1.0, 1e4])
    x = np.array([2.0, -1.0, 3e-4])
    got = kernels.lstsq_unit_columns(np.column_stack([A, np.zeros(200)]), A @ x)
    np.testing.assert_allclose(got[:3], x, rtol=1e-10)
    assert got[3] == 0.0


def _clipped(v):
    return np.maximum(np.minimum(v, LIMIT), -LIMIT)


# The numpy forms the compiled functions replaced (functions.py): the same bits are promised.
NUMPY_FORMS = {
    "+": lambda a, b: _clipped(a + b),
    "-": lambda a, b: _clipped(a - b),
    "*": lambda a, b: _clipped(a * b),
    "square": lambda a: _clipped(a * a),
    "cube": lambda a: _clipped(a * a * a),
    "bent_identity": lambda a: _clipped((np.sqrt(a * a + 1.0) - 1.0) * 0.5 + a),
    "sqrt": lambda a: np.sqrt(np.abs(a)),
    "log": lambda a: _clipped(kernels.log(np.abs(a))),
    "exp": lambda a: _clipped(kernels.exp(np.minimum(a, EXP_MAX))),
}


@pytest.mark.parametrize("name", sorted(NUMPY_FORMS))
def test_the_compiled_functions_give_the_bits_of_their_numpy_form(name):
    rng = np.random.default_rng(7)
    edge = [0.0, -0.0, 1.0, -1.0, 1e-300, -1e-300, 5e-324, LIMIT, -LIMIT, 1e200, -1e200, 1e99, 700.0, 240.0,
            np.nan, np.inf, -np.inf]
    a = np.concatenate([edge, rng.standard_normal(500) * 10.0 ** rng.uniform(-12, 60, 500)])
    b = np.concatenate([edge[::-1], rng.standard_normal(500) * 10.0 ** rng.uniform(-12, 60, 500)])
    f = FUNCTIONS[name]
    args = (a, b) if f.arity == 2 else (a,)
    with np.errstate(all="ignore"):  # the edges overflow in numpy's temporaries, as meant
        expect = NUMPY_FORMS[name](*args)
    assert f.impl(*args).tobytes() == expect.tobytes()


def test_a_transformed_variable_sums_its_terms_in_order_and_clips():
    rng = np.random.default_rng(8)
    X = rng.standard_normal((3, 40)) * 10.0 ** rng.uniform(-5, 5, (3, 40))
    X[2, :4] = LIMIT
    for c in ([0.3, 2.0, 0.0, -1e-3], [1e100, 1e5, 3.0, 7.0], [-2.0, 0.0, 0.0, 0.0]):
        expect = np.full(40, c[0])
        for j, cj in enumerate(c[1:]):
            if cj != 0.0:
                expect += cj * X[j]
        got = _transformed_output(np.array(c), X)
        assert got.tobytes() == _clipped(expect).tobytes()
