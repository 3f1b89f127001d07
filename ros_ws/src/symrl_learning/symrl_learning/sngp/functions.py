"""The elementary function set of SNGP, by name.

Every function maps finite float64 arrays to finite float64 arrays: outputs
that could grow are clipped to [-LIMIT, LIMIT]. LIMIT is chosen so that no
single operation on clipped inputs can overflow (LIMIT**3 = 1e300 < 1.8e308),
hence no inf, and so no nan (inf - inf, 0 * inf, sin(inf)), can ever appear in
a node output, whatever the depth. The same implementations serve the
evolution and the evaluation of extracted expressions, so a model evaluates
identically wherever it runs.

Names used in expression text (see expression.py): the binary operators are
printed infix ``+ - *``; the unary functions as calls, e.g. ``sin(x0)``.

``sqrt(a)`` and ``log(a)`` are protected, as is usual in genetic programming: sqrt(|a|) and log(|a|),
so they are defined on every input and are the plain functions where their argument is positive (the
Nguyen benchmarks' log(x + 1), sqrt(x) and x^y = exp(y log x) are closed forms in a set with them).

Piecewise functions: ``max0(a)`` = max(0, a) (the hinge) and ``abs(a)``. SNGP
uses them as any other node: a hinge over a linear combination of lags names
a contact or a saturation (the hopper's foot below the ground is
max0(-(2 y2[k] - y2[k-1])) in effect), and min/max of two subtrees need no
node of their own: max(a, b) = b + max0(a - b), min(a, b) = a - max0(a - b).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numba
import numpy as np

from . import kernels

LIMIT = 1e100


# The operations that clip to [-LIMIT, LIMIT], compiled (numba, no fast-math): one pass over the rows
# instead of numpy's three (operation, np.minimum, np.maximum) and their temporaries. Tree evaluation is a
# third of a search's time, and most of a node's cost was those calls. Each computes what the numpy form
# does, operation by operation (IEEE-exact elementwise), and clips as np.minimum / np.maximum do (a nan
# passes), so the bits are the same.


@numba.njit(cache=True, nogil=True, inline="always")
def limited(v):
    if v > LIMIT:
        return LIMIT
    if v < -LIMIT:
        return -LIMIT
    return v


@numba.njit(cache=True, nogil=True)
def _add(a, b):
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        out[i] = limited(a[i] + b[i])
    return out


@numba.njit(cache=True, nogil=True)
def _sub(a, b):
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        out[i] = limited(a[i] - b[i])
    return out


@numba.njit(cache=True, nogil=True)
def _mul(a, b):
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        out[i] = limited(a[i] * b[i])
    return out


@numba.njit(cache=True, nogil=True)
def _square(a):
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        out[i] = limited(a[i] * a[i])
    return out


@numba.njit(cache=True, nogil=True)
def _cube(a):
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        out[i] = limited(a[i] * a[i] * a[i])
    return out


@numba.njit(cache=True, nogil=True)
def _bent_identity(a):
    # (sqrt(x^2 + 1) - 1) / 2 + x; x^2 stays finite because |x| <= LIMIT.
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        x = a[i]
        out[i] = limited((math.sqrt(x * x + 1.0) - 1.0) * 0.5 + x)
    return out


# sin and cos from kernels.py, and exp and log below as there: the C library's on every machine (numpy's own
# SIMD versions differ).
_sin = kernels.sin
_cos = kernels.cos


@numba.njit(cache=True, nogil=True)
def _sqrt(a):
    # Protected, as usual in genetic programming: sqrt(|a|), defined everywhere (and exact on a >= 0).
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        out[i] = math.sqrt(abs(a[i]))
    return out


@numba.njit(cache=True, nogil=True)
def _log(a):
    # Protected: log(|a|), log(0) = -inf clipped to -LIMIT; exact on a > 0. The C library's log, as kernels.log.
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        v = abs(a[i])
        out[i] = limited(math.log(v) if v > 0.0 else (-math.inf if v == 0.0 else math.nan))
    return out


EXP_MAX = math.log(LIMIT)  # exp of anything above is clipped to LIMIT anyway: no overflow on the way


@numba.njit(cache=True, nogil=True)
def _exp(a):
    # exp(min(a, EXP_MAX)), clipped; a nan passes, as through np.minimum. The C library's exp, as kernels.exp.
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        x = a[i]
        out[i] = limited(math.exp(EXP_MAX if x > EXP_MAX else x))
    return out


def _sign(a):
    return np.sign(a)


def _max0(a):
    # The hinge max(0, a): contact (a foot below the ground), saturation, dead zones. Written as a
    # comparison, not np.maximum, so that the compiled program (program.py) gives the same bits.
    return np.where(a > 0.0, a, 0.0)


def _abs(a):
    return np.abs(a)


def _sym_max0(x):
    import sympy

    return sympy.Max(0, x)


def _sym_bent(x):
    import sympy

    return (sympy.sqrt(x**2 + 1) - 1) / 2 + x


def _sym(name):
    def build(*args):
        import sympy

        return getattr(sympy, name)(*args)

    return build


@dataclass(frozen=True)
class Function:
    """One elementary function: its name in text, arity, and two semantics."""

    name: str
    arity: int
    impl: Callable[..., np.ndarray]
    to_sympy: Callable
    infix: bool = False  # printed as "(a op b)" instead of "name(a)"

    def __reduce__(self):
        # Pickled by name (a fitted estimator keeps its population, whose nodes refer to these).
        return (_by_name, (self.name,))


def _by_name(name: str) -> "Function":
    return FUNCTIONS[name]


FUNCTIONS: dict[str, Function] = {
    f.name: f
    for f in (
        Function("+", 2, _add, lambda a, b: a + b, infix=True),
        Function("-", 2, _sub, lambda a, b: a - b, infix=True),
        Function("*", 2, _mul, lambda a, b: a * b, infix=True),
        Function("square", 1, _square, lambda a: a**2),
        Function("cube", 1, _cube, lambda a: a**3),
        Function("bent_identity", 1, _bent_identity, _sym_bent),
        Function("sin", 1, _sin, _sym("sin")),
        Function("cos", 1, _cos, _sym("cos")),
        Function("sqrt", 1, _sqrt, lambda a: _sym("sqrt")(_sym("Abs")(a))),
        Function("log", 1, _log, lambda a: _sym("log")(_sym("Abs")(a))),
        Function("exp", 1, _exp, _sym("exp")),
        Function("sign", 1, _sign, _sym("sign")),
        Function("max0", 1, _max0, _sym_max0),
        Function("abs", 1, _abs, _sym("Abs")),
    )
}

# Aliases accepted in a function-set specification (never written to text).
ALIASES = {"add": "+", "sub": "-", "mul": "*", "bent": "bent_identity", "bentidentity": "bent_identity"}

ARM_SET = ("*", "+", "-", "sin", "cos", "sign")
HOPPER_SET = ("*", "+", "-", "square", "cube", "bent_identity")


def resolve_function_set(spec) -> tuple[Function, ...]:
    """Functions from names (a sequence, or one string split on spaces/commas).

    Raises ValueError on an unknown name or an empty set; duplicates collapse.
    """
    if isinstance(spec, str):
        names = spec.replace(",", " ").split()
    else:
        names = list(spec)
    out: list[Function] = []
    for raw in names:
        name = ALIASES.get(str(raw).strip().lower(), str(raw).strip())
        if name not in FUNCTIONS:
            raise ValueError(f"unknown function {raw!r}; known: {sorted(FUNCTIONS)}")
        if FUNCTIONS[name] not in out:
            out.append(FUNCTIONS[name])
    if not out:
        raise ValueError("the function set is empty")
    return tuple(out)
