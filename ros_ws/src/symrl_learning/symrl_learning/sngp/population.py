"""The SNGP population: a linear array of nodes forming a DAG, with cached outputs.

Layout by index (operands always come from lower indices, so the array is a
DAG and every node is the root of an expression)::

    [ identity | constants | transformed variables | tail functions | head functions ]

This is the authors' [constants | head | transformed | tail | identity] order
read from the other end: their operands point towards the identity end, ours
towards index 0. The head nodes are the pool the model's features are picked
from (features.py); tail nodes are building blocks only.

Terminals have depth 1, a function node 1 + the depth of its deepest operand;
every node keeps depth <= max_depth (checked at every mutation).

Node outputs over the training rows are cached. A mutation marks the node
and its transitive dependents dirty; dirty nodes are evaluated lazily, only
when a head node needs them, so a change in a part of the array no head uses
costs nothing. Every change of a generation is journaled so that a rejected
mutation is undone exactly (structure, depths, cached outputs, dirty flags).
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import numba
import numpy as np

from symrl_common.numbers import is_finite_number

from .expression import Call, Const, Node, Var
from .functions import LIMIT, Function, limited, resolve_function_set

IDENT, CONST, LTV, FUNC = 0, 1, 2, 3
COEF_LIMIT = 1e40  # bound on constants and transformed-variable coefficients


@dataclass(frozen=True)
class Layout:
    n_vars: int
    n_constants: int
    n_transformed: int
    n_tail: int
    n_head: int

    @property
    def size(self) -> int:
        return self.n_vars + self.n_constants + self.n_transformed + self.n_tail + self.n_head

    @property
    def const_start(self) -> int:
        return self.n_vars

    @property
    def ltv_start(self) -> int:
        return self.n_vars + self.n_constants

    @property
    def func_start(self) -> int:
        return self.ltv_start + self.n_transformed

    @property
    def head_start(self) -> int:
        return self.size - self.n_head

    @classmethod
    def for_size(cls, population_size, n_vars, n_head, n_constants, n_transformed):
        n_tail = population_size - n_vars - n_constants - n_transformed - n_head
        if n_head < 1 or n_tail < 0 or min(n_constants, n_transformed) < 0:
            raise ValueError(
                f"population_size {population_size} cannot hold {n_vars} inputs, "
                f"{n_constants} constants, {n_transformed} transformed variables and {n_head} head nodes"
            )
        return cls(n_vars, n_constants, n_transformed, n_tail, n_head)


@numba.njit(cache=True, nogil=True)
def _transformed_output(c, XT):
    """A transformed variable's output, clipped: c0 + c1 x1 + c2 x2 + ... summed left to right over the
    nonzero coefficients (XT: the clipped input columns as rows). Compiled (as numpy it was a call and a
    temporary per input); the same bits as that sum's numpy form."""
    n = XT.shape[1]
    out = np.full(n, c[0])
    for j in range(1, c.shape[0]):
        cj = c[j]
        if cj != 0.0:
            for r in range(n):
                out[r] += cj * XT[j - 1, r]
    for r in range(n):
        out[r] = limited(out[r])
    return out


class Population:
    """Node array, cached outputs on one X, and the journal of the current generation."""

    def __init__(self, layout: Layout, functions: tuple[Function, ...], max_depth: int, X: np.ndarray,
                 rng: random.Random, const_range=(-5.0, 5.0)):
        if max_depth < 2:
            raise ValueError(f"max_depth must be >= 2, got {max_depth}")
        self._blank(layout, functions, max_depth)
        X = np.asarray(X, dtype=float)
        std = X.std(axis=0) if X.ndim == 2 and X.shape[0] > 1 else np.ones(layout.n_vars)
        # Input scales, so that transformed-variable coefficients start and move in proportion.
        self._xscale = [float(s) if np.isfinite(s) and s > 0 else 1.0 for s in np.atleast_1d(std)]
        self._anchor_rows = X if X.ndim == 2 and len(X) else np.zeros((1, layout.n_vars))
        self._init_structure(rng, const_range)
        del self._anchor_rows
        self.set_data(X)

    def _blank(self, layout: Layout, functions: tuple[Function, ...], max_depth: int) -> None:
        """Every node a terminal of depth 1 with no operands, no data: what a structure is filled into."""
        self.layout = layout
        self.functions = functions
        self.arity = [f.arity for f in functions]
        self.impl = [f.impl for f in functions]
        self.max_depth = max_depth
        L = layout.size
        self.kind = [IDENT] * layout.n_vars + [CONST] * layout.n_constants + [LTV] * layout.n_transformed
        self.kind += [FUNC] * (L - len(self.kind))
        self.fn = [0] * L
        self.a = [0] * L
        self.b = [0] * L
        self.cval: list = [None] * L  # constant value, or LTV coefficients [c0, c_1..c_nv]
        self.depth = [1] * L
        self.deps: list[list[int]] = [[] for _ in range(L)]
        self.vals: list[np.ndarray | None] = [None] * L
        self.dirty = [True] * L
        self._journal: list | None = None

    def _link(self, i) -> None:
        """Function node i's depth, and i in its operands' dependents lists (built bottom-up)."""
        ops = self._active_ops(i)
        self.depth[i] = 1 + max(self.depth[j] for j in ops)
        for j in ops:
            self.deps[j].append(i)

    # ------------------------------------------------------------ structure

    def _active_ops(self, i):
        if self.kind[i] != FUNC:
            return ()
        return (self.a[i], self.b[i]) if self.arity[self.fn[i]] == 2 else (self.a[i],)

    def _random_operand(self, rng, i, max_op_depth):
        # Uniform over lower nodes; retry a few times, then fall back to a terminal.
        for _ in range(16):
            j = rng.randrange(i)
            if self.depth[j] <= max_op_depth:
                return j
        return rng.randrange(self.layout.func_start)

    def _random_ltv(self, rng):
        # c0 + sum c_j x_j over one or two inputs. Gains are spread over four decades
        # (log-uniform, in units of the inputs' spread) so that some transforms start
        # steep: a steep affine map under bent_identity or sign is a hinge or a step.
        # The offset puts the transform's zero (the kink of such a hinge) at a random
        # training row, so it falls inside the data whatever the steepness.
        nv = self.layout.n_vars
        coef = [0.0] * (nv + 1)
        gain = 10.0 ** rng.uniform(-1.0, 3.0)
        anchor = self._anchor_rows[rng.randrange(len(self._anchor_rows))]
        for j in rng.sample(range(nv), k=min(nv, rng.choice((1, 2)))):
            coef[j + 1] = min(max(rng.gauss(0.0, gain) / self._xscale[j], -COEF_LIMIT), COEF_LIMIT)
        coef[0] = -sum(c * float(anchor[j]) for j, c in enumerate(coef[1:])) + rng.gauss(0.0, 0.1 * gain)
        coef[0] = min(max(coef[0], -COEF_LIMIT), COEF_LIMIT)
        return coef

    def _init_structure(self, rng, const_range):
        lay = self.layout
        for i in range(lay.const_start, lay.ltv_start):
            self.cval[i] = rng.uniform(*const_range)
        for i in range(lay.ltv_start, lay.func_start):
            self.cval[i] = self._random_ltv(rng)
        for i in range(lay.func_start, lay.size):
            f = rng.randrange(len(self.functions))
            self.fn[i] = f
            self.a[i] = self._random_operand(rng, i, self.max_depth - 1)
            self.b[i] = self._random_operand(rng, i, self.max_depth - 1)
            self._link(i)

    def set_data(self, X: np.ndarray):
        """Adopt new input rows: every cached output becomes dirty (structure kept)."""
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.layout.n_vars:
            raise ValueError(f"X must have shape (n, {self.layout.n_vars}), got {X.shape}")
        self.X = X.copy()  # our own: the cache must not change under a caller's in-place edit
        self.n = X.shape[0]
        # The clipped input columns as the rows of one array (what _transformed_output reads), and as those rows.
        self._XT = np.ascontiguousarray(np.clip(X.T, -LIMIT, LIMIT))
        self._cols = list(self._XT)
        self.vals = [None] * self.layout.size
        self.dirty = [True] * self.layout.size
        for i in range(self.layout.n_vars):
            self.vals[i] = self._cols[i]
            self.dirty[i] = False

    # ----------------------------------------------------------- evaluation

    def _compute(self, i) -> np.ndarray:
        k = self.kind[i]
        if k == FUNC:
            f = self.fn[i]
            if self.arity[f] == 2:
                return self.impl[f](self.vals[self.a[i]], self.vals[self.b[i]])
            return self.impl[f](self.vals[self.a[i]])
        if k == CONST:
            return np.full(self.n, min(max(self.cval[i], -LIMIT), LIMIT))
        if k == LTV:
            return _transformed_output(np.asarray(self.cval[i], dtype=np.float64), self._XT)
        return self._cols[i]

    def evaluate(self, i):
        """Make node i clean, evaluating its dirty operands first."""
        if not self.dirty[i]:
            return
        for j in self._active_ops(i):
            if self.dirty[j]:
                self.evaluate(j)
        if self._journal is not None and self._stamp[i] != self._step:
            self._stamp[i] = self._step
            self._journal.append((i, self.vals[i], True))
        self.vals[i] = self._compute(i)
        self.dirty[i] = False

    def full_outputs(self) -> list[np.ndarray]:
        """Every node's output recomputed from scratch (for checking the cache)."""
        out: list = [None] * self.layout.size
        saved = self.vals
        self.vals = out
        try:
            for i in range(self.layout.size):
                out[i] = self._compute(i)
        finally:
            self.vals = saved
        return out

    # -------------------------------------------------------------- journal

    def begin(self):
        """Start a generation: changes from here on can be undone by revert()."""
        self._journal = []
        self._struct: list = []
        self._step = getattr(self, "_step", 0) + 1
        if not hasattr(self, "_stamp") or len(self._stamp) != self.layout.size:
            self._stamp = [0] * self.layout.size

    def commit(self):
        self._journal = None
        self._struct = []

    def revert(self):
        for i, old, was_dirty in reversed(self._journal):
            self.vals[i] = old
            self.dirty[i] = was_dirty
        for undo in reversed(self._struct):
            undo()
        self._journal = None
        self._struct = []

    def _mark_dirty(self, i, heads: list):
        # Invariant: a dirty node's dependents are dirty, so stop at dirty ones.
        hs = self.layout.head_start
        stack = [i]
        while stack:
            k = stack.pop()
            if self.dirty[k]:
                continue
            self.dirty[k] = True
            self._stamp[k] = self._step
            self._journal.append((k, self.vals[k], False))
            if k >= hs:
                heads.append(k)
            stack.extend(self.deps[k])

    # ------------------------------------------------------------ mutation

    def _set_operands(self, i, fn, a, b) -> bool:
        """Rewire node i; False (and nothing changed) if a depth would exceed the limit."""
        old = (self.fn[i], self.a[i], self.b[i])
        old_ops = self._active_ops(i)
        self.fn[i], self.a[i], self.b[i] = fn, a, b
        new_ops = self._active_ops(i)
        changed = self._update_depths(i)
        if changed is None:
            self.fn[i], self.a[i], self.b[i] = old
            return False
        for j in old_ops:
            self.deps[j].remove(i)
        for j in new_ops:
            self.deps[j].append(i)

        def undo():
            for j in new_ops:
                self.deps[j].remove(i)
            for j in old_ops:
                self.deps[j].append(i)
            self.fn[i], self.a[i], self.b[i] = old
            for k, d in changed:
                self.depth[k] = d

        self._struct.append(undo)
        return True

    def _update_depths(self, i):
        """Recompute depths from node i upwards; list of (node, old depth), or None if over the limit."""
        changed = []
        todo = {i}
        order = [i]
        limit = self.max_depth
        # Dependents always have larger indices: process in increasing index order.
        while order:
            k = min(order)
            order.remove(k)
            todo.discard(k)
            ops = self._active_ops(k)
            d = 1 + max(self.depth[j] for j in ops) if ops else 1
            if d == self.depth[k]:
                continue
            if d > limit:
                for n, od in changed:
                    self.depth[n] = od
                return None
            changed.append((k, self.depth[k]))
            self.depth[k] = d
            for m in self.deps[k]:
                if m not in todo:
                    todo.add(m)
                    order.append(m)
        return changed

    def _set_value(self, i, value):
        old = self.cval[i]
        self.cval[i] = value

        def undo():
            self.cval[i] = old

        self._struct.append(undo)

    def mutate(self, rng: random.Random, const_sigma: float, i: int | None = None) -> list[int] | None:
        """One random mutation; the head nodes it makes dirty, or None if nothing changed."""
        lay = self.layout
        if i is None:
            i = rng.randrange(lay.const_start, lay.size)
        k = self.kind[i]
        if k == CONST:
            # Noise relative to the value beyond 1, so constants can also move across scales.
            c = self.cval[i]
            c += rng.gauss(0.0, const_sigma * max(1.0, abs(c)))
            self._set_value(i, min(max(c, -COEF_LIMIT), COEF_LIMIT))
        elif k == LTV:
            self._set_value(i, self._mutate_ltv(rng, self.cval[i]))
        elif k == FUNC:
            if not self._mutate_function_node(rng, i):
                return None
        else:
            return None
        heads: list[int] = []
        self._mark_dirty(i, heads)
        return heads

    def _mutate_ltv(self, rng, coef):
        coef = list(coef)
        j = rng.randrange(len(coef))
        scale = 1.0 if j == 0 else 1.0 / self._xscale[j - 1]
        if j > 0 and coef[j] != 0.0 and rng.random() < 0.2:
            coef[j] = 0.0  # drop the variable from the transform
        else:
            # Bounded, so that c0 + sum(c_j x_j) stays finite for any |x_j| <= LIMIT;
            # relative beyond the input's scale, so a steep transform can be reached.
            step = rng.gauss(0.0, 0.3 * max(scale, abs(coef[j])))
            coef[j] = min(max(coef[j] + step, -COEF_LIMIT), COEF_LIMIT)
        return coef

    def _mutate_function_node(self, rng, i) -> bool:
        fn, a, b = self.fn[i], self.a[i], self.b[i]
        nf = len(self.functions)
        for _ in range(4):
            if nf > 1 and rng.random() < 0.5:
                new_fn = rng.randrange(nf - 1)
                new_fn += new_fn >= fn
                new_b = b
                if self.arity[new_fn] == 2 and self.arity[fn] == 1:
                    new_b = rng.randrange(i)  # the old second operand was inactive
                if self._set_operands(i, new_fn, a, new_b):
                    return True
            else:
                j = rng.randrange(i)
                if self.arity[fn] == 2 and rng.random() < 0.5:
                    ok = j != b and self._set_operands(i, fn, a, j)
                else:
                    ok = j != a and self._set_operands(i, fn, j, b)
                if ok:
                    return True
        return False

    # ------------------------------------------------------------- copying

    def copy(self) -> "Population":
        """An independent population sharing only the immutable input columns."""
        new = object.__new__(Population)
        new.__dict__.update(self.__dict__)
        new.fn = list(self.fn)
        new.a = list(self.a)
        new.b = list(self.b)
        new.cval = [list(c) if isinstance(c, list) else c for c in self.cval]
        new.depth = list(self.depth)
        new.deps = [list(d) for d in self.deps]
        new.vals = list(self.vals)  # arrays are never written in place once cached
        new.dirty = list(self.dirty)
        new._journal = None
        new._struct = []
        if hasattr(self, "_stamp"):
            new._stamp = list(self._stamp)
        return new

    def strip(self):
        """Drop the cached outputs and data (for pickling a finished population)."""
        self.vals = [None] * self.layout.size
        self.dirty = [True] * self.layout.size
        self.X = None
        self._cols = None
        self._XT = None

    # ---------------------------------------------------------- structure

    def structure(self) -> dict:
        """The population without its data, as plain JSON-ready lists: what a later search, in another
        process, continues from (``from_structure``). Cached outputs are not kept: the next search
        evaluates the nodes on its own rows."""
        lay = self.layout
        return {"layout": [lay.n_vars, lay.n_constants, lay.n_transformed, lay.n_tail, lay.n_head],
                "functions": [f.name for f in self.functions], "max_depth": self.max_depth,
                "xscale": [float(v) for v in self._xscale],
                "constants": [float(self.cval[i]) for i in range(lay.const_start, lay.ltv_start)],
                "transformed": [[float(c) for c in self.cval[i]] for i in range(lay.ltv_start, lay.func_start)],
                "nodes": [[self.fn[i], self.a[i], self.b[i]] for i in range(lay.func_start, lay.size)]}

    @classmethod
    def from_structure(cls, doc: dict, X: np.ndarray) -> "Population":
        """A population rebuilt from ``structure()`` and evaluated lazily on X; ValueError naming the
        field when the document is not a population (``check_structure``)."""
        layout, functions = check_structure(doc)
        new = object.__new__(cls)
        new._blank(layout, functions, int(doc["max_depth"]))
        for i, c in enumerate(doc["constants"], layout.const_start):
            new.cval[i] = float(c)
        for i, coef in enumerate(doc["transformed"], layout.ltv_start):
            new.cval[i] = [float(c) for c in coef]
        for i, (f, a, b) in enumerate(doc["nodes"], layout.func_start):
            new.fn[i], new.a[i], new.b[i] = f, a, b
            new._link(i)
        new._xscale = [float(v) for v in doc["xscale"]]
        new.set_data(X)
        return new

    # ------------------------------------------------------------ exporting

    def to_expression(self, i, memo=None) -> Node:
        """The expression rooted at node i (shared sub-DAGs become shared objects)."""
        if memo is None:
            memo = {}
        hit = memo.get(i)
        if hit is not None:
            return hit
        k = self.kind[i]
        if k == IDENT:
            node = Var(i)
        elif k == CONST:
            node = Const(float(self.cval[i]))
        elif k == LTV:
            node = _affine(self.cval[i])
        else:
            f = self.functions[self.fn[i]]
            node = Call(f.name, tuple(self.to_expression(j, memo) for j in self._active_ops(i)))
        memo[i] = node
        return node

    def check_invariants(self):
        """Raise AssertionError if the DAG order, depths or dependents lists are inconsistent."""
        L = self.layout.size
        deps = [[] for _ in range(L)]
        for i in range(L):
            ops = self._active_ops(i)
            for j in ops:
                assert 0 <= j < i, f"node {i} has operand {j} not below it"
                deps[j].append(i)
            d = 1 + max(self.depth[j] for j in ops) if ops else 1
            assert d == self.depth[i], f"node {i}: depth {self.depth[i]} recorded, {d} actual"
            assert d <= self.max_depth, f"node {i}: depth {d} over the limit {self.max_depth}"
        for i in range(L):
            assert sorted(deps[i]) == sorted(self.deps[i]), f"node {i}: dependents list out of date"
            if self.dirty[i]:
                assert all(self.dirty[k] for k in self.deps[i]), f"dirty node {i} has a clean dependent"


def _affine(coef) -> Node:
    """c0 + c1*x0 + ... as an expression tree, zero terms left out."""
    node: Node = Const(float(coef[0]))
    for j, cj in enumerate(coef[1:]):
        if cj != 0.0:
            node = Call("+", (node, Call("*", (Const(float(cj)), Var(j)))))
    return node


def check_structure(doc) -> tuple[Layout, tuple[Function, ...]]:
    """The layout and functions of a ``Population.structure()`` document; ValueError naming the first
    field that is wrong (the document may come from a file)."""
    if not isinstance(doc, dict):
        raise ValueError(f"a population must be a mapping, got {type(doc).__name__}")
    missing = [k for k in ("layout", "functions", "max_depth", "xscale", "constants", "transformed", "nodes")
               if k not in doc]
    if missing:
        raise ValueError(f"population: missing {missing}")
    sizes = doc["layout"]
    if not (isinstance(sizes, list) and len(sizes) == 5 and all(_is_int(v) and v >= 0 for v in sizes)
            and sizes[0] >= 1 and sizes[4] >= 1):
        raise ValueError(f"population.layout: five counts (inputs >= 1, constants, transformed, tail, "
                         f"head >= 1), got {sizes!r}")
    layout = Layout(*(int(v) for v in sizes))
    if not isinstance(doc["functions"], list):
        raise ValueError(f"population.functions: a list of names, got {doc['functions']!r}")
    functions = resolve_function_set(doc["functions"])
    if len(functions) != len(doc["functions"]):
        raise ValueError(f"population.functions: names repeated in {doc['functions']!r}")
    max_depth = doc["max_depth"]
    if not (_is_int(max_depth) and max_depth >= 2):
        raise ValueError(f"population.max_depth: an integer >= 2, got {max_depth!r}")
    _check_numbers("population.xscale", doc["xscale"], layout.n_vars, positive=True)
    _check_numbers("population.constants", doc["constants"], layout.n_constants)
    if not (isinstance(doc["transformed"], list) and len(doc["transformed"]) == layout.n_transformed):
        raise ValueError(f"population.transformed: {layout.n_transformed} coefficient lists expected")
    for k, coef in enumerate(doc["transformed"]):
        _check_numbers(f"population.transformed[{k}]", coef, layout.n_vars + 1)
    nodes = doc["nodes"]
    if not (isinstance(nodes, list) and len(nodes) == layout.n_tail + layout.n_head):
        raise ValueError(f"population.nodes: {layout.n_tail + layout.n_head} function nodes expected")
    depth = [1] * layout.size
    for k, node in enumerate(nodes):
        i = layout.func_start + k
        if not (isinstance(node, list) and len(node) == 3 and all(_is_int(v) for v in node)):
            raise ValueError(f"population.nodes[{k}]: [function, operand, operand] integers, got {node!r}")
        f, a, b = node
        if not 0 <= f < len(functions):
            raise ValueError(f"population.nodes[{k}]: function {f} of {len(functions)}")
        ops = (a, b) if functions[f].arity == 2 else (a,)
        if not all(0 <= j < i for j in (a, b)):  # the unused operand too: a mutation may make it used
            raise ValueError(f"population.nodes[{k}]: operands {a}, {b} must lie below the node ({i})")
        depth[i] = 1 + max(depth[j] for j in ops)
        if depth[i] > max_depth:
            raise ValueError(f"population.nodes[{k}]: depth {depth[i]} over max_depth {max_depth}")
    return layout, functions


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _check_numbers(field: str, values, n: int, positive: bool = False) -> None:
    if not (isinstance(values, list) and len(values) == n):
        got = f"{len(values)}" if isinstance(values, list) else type(values).__name__
        raise ValueError(f"{field}: {n} numbers expected, got {got}")
    for v in values:
        if not (is_finite_number(v) and (not positive or v > 0)):
            raise ValueError(f"{field}: {v!r:.40} is not a finite{' positive' if positive else ''} number")


