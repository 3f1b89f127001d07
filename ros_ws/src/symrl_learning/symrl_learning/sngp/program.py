"""Straight-line programs for fast evaluation of fitted expressions.

``evaluate`` (expression.py) walks the trees recursively and clips every
node's output to [-LIMIT, LIMIT]. On the few rows of a control step that costs
more in Python and numpy call overhead than in arithmetic, and the policy node
evaluates a model and a V-function on every measurement.

A Program lists the distinct nodes of all features once, in dependency order,
as single numpy ufunc calls writing into the rows of one preallocated array,
without the clips. The clips change nothing as long as no value reaches
LIMIT in magnitude (then every clip is the identity, and every other operation
is the same IEEE arithmetic in the same order), so one check of the whole
array after the run decides: if any value, intermediate ones included, is not
finite or exceeds LIMIT, the result is recomputed by ``evaluate``. Either way
the output is bit for bit what ``evaluate`` gives.
"""

from __future__ import annotations

import numpy as np

from .expression import Call, Const, Node, Var, evaluate
from .functions import LIMIT

# One unary or binary ufunc per node; cube and bent_identity expand into the
# same operations, in the same order, as their implementations in functions.py.
_BINARY = {"+": np.add, "-": np.subtract, "*": np.multiply}
_UNARY = {"sin": np.sin, "cos": np.cos, "sign": np.sign}


class Program:
    def __init__(self, features: tuple[Node, ...]):
        self.features = tuple(features)
        self.slot: dict[Node, int] = {}
        self.consts: list[tuple[int, float]] = []  # (slot, clipped value)
        self.vars: list[tuple[int, int]] = []  # (slot, column)
        self.code: list[tuple] = []  # (ufunc, out slot, in slot, in slot or None)
        self.n_slots = 0
        self.outputs = [self._emit(f) for f in self.features]
        self._buffer: tuple[int, np.ndarray, list] | None = None  # (rows, work, row views)

    def _new(self) -> int:
        self.n_slots += 1
        return self.n_slots - 1

    def _emit(self, node: Node) -> int:
        hit = self.slot.get(node)
        if hit is not None:
            return hit
        if isinstance(node, Const):
            s = self._new()
            self.consts.append((s, min(max(node.value, -LIMIT), LIMIT)))
        elif isinstance(node, Var):
            s = self._new()
            self.vars.append((s, node.index))
        else:
            args = [self._emit(a) for a in node.args]
            s = self._call(node.name, args)
        self.slot[node] = s
        return s

    def _op(self, fn, a: int, b: int | None = None) -> int:
        s = self._new()
        self.code.append((fn, s, a, b))
        return s

    def _call(self, name: str, args: list[int]) -> int:
        if name in _BINARY:
            return self._op(_BINARY[name], *args)
        (a,) = args
        if name in _UNARY:
            return self._op(_UNARY[name], a)
        if name == "square":
            return self._op(np.multiply, a, a)
        if name == "cube":  # (a * a) * a
            return self._op(np.multiply, self._op(np.multiply, a, a), a)
        if name == "bent_identity":  # ((sqrt(a * a + 1) - 1) * 0.5) + a
            one, half = self._const(1.0), self._const(0.5)
            t = self._op(np.add, self._op(np.multiply, a, a), one)
            t = self._op(np.multiply, self._op(np.subtract, self._op(np.sqrt, t), one), half)
            return self._op(np.add, t, a)
        raise ValueError(f"no program for function {name!r}")

    def _const(self, value: float) -> int:
        s = self._new()
        self.consts.append((s, value))
        return s

    def _work(self, n: int):
        """The work array for n rows, with the constants filled in (kept for the next call)."""
        if self._buffer is None or self._buffer[0] != n:
            work = np.empty((self.n_slots, n))
            rows = list(work)  # one view per slot, made once
            for s, value in self.consts:
                rows[s].fill(value)
            self._buffer = (n, work, rows)
        return self._buffer[1], self._buffer[2]

    def run(self, X: np.ndarray) -> list[np.ndarray]:
        """Each feature's values on the rows of X, exactly as ``evaluate`` gives them."""
        work, rows = self._work(X.shape[0])
        for s, col in self.vars:
            rows[s][:] = X[:, col]
        with np.errstate(all="ignore"):
            for fn, out, a, b in self.code:
                if b is None:
                    fn(rows[a], out=rows[out])
                else:
                    fn(rows[a], rows[b], out=rows[out])
            ok = bool(np.abs(work).max() <= LIMIT)  # False for nan too
        if not ok:  # a clip would have acted somewhere: the exact slow path
            memo: dict = {}
            return [evaluate(f, X, memo) for f in self.features]
        return [rows[s].copy() for s in self.outputs]  # the work array is reused
