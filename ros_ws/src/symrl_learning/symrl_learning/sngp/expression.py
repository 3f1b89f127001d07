"""Expression trees of fitted models: text form, whitelisting parser, evaluator.

Text grammar (what ``to_text`` writes and ``parse`` reads)::

    expr    := term (('+' | '-') term)*
    term    := unary ('*' unary)*
    unary   := '-' NUMBER | primary
    primary := NUMBER | VARIABLE | FUNC '(' expr ')' | '(' expr ')'

VARIABLE is ``x<i>`` (column i of the model input, 0-based); FUNC is a unary
function of functions.py (``square cube bent_identity sin cos sign max0 abs``); the
binary operators are the ``+ - *`` of functions.py, with their clipping.
Numbers are Python float reprs, so they round-trip exactly. ``to_text`` fully
parenthesises every binary operation, so parse(to_text(e)) == e node for node.

Nothing is ever evaluated by Python's ``eval``: the parser only builds the
node types below from whitelisted tokens, and refuses anything else with a
``ExpressionError`` (a ValueError) that says where.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from .functions import FUNCTIONS, LIMIT

MAX_TEXT = 1_000_000  # characters in one expression
MAX_NESTING = 200  # parentheses / calls deep


class ExpressionError(ValueError):
    """A text is not an expression of the whitelisted grammar."""


@dataclass(frozen=True, eq=True)
class Const:
    value: float = field(compare=False)
    # Equality by bits, not by float ==: -0.0 and 0.0 stay distinct constants.
    bits: str = field(init=False, repr=False, default="")

    def __post_init__(self):
        if not math.isfinite(self.value):
            raise ExpressionError(f"constant {self.value!r} is not finite")
        object.__setattr__(self, "bits", float(self.value).hex())


@dataclass(frozen=True, eq=True)
class Var:
    index: int


@dataclass(frozen=True, eq=True)
class Call:
    name: str
    args: tuple = field(default=())
    # Levels of the tree below and including this node; kept so the parser can
    # refuse over-deep trees before anything recurses on them.
    height: int = field(default=0, compare=False, repr=False)

    def __post_init__(self):
        h = 1 + max((a.height if isinstance(a, Call) else 1) for a in self.args)
        object.__setattr__(self, "height", h)


Node = Const | Var | Call


# ----------------------------------------------------------------- printing


def to_text(node: Node) -> str:
    """The canonical text of an expression (see the module grammar)."""
    if isinstance(node, Const):
        return repr(float(node.value))
    if isinstance(node, Var):
        return f"x{node.index}"
    fn = FUNCTIONS[node.name]
    if fn.infix:
        a, b = node.args
        return f"({to_text(a)} {node.name} {to_text(b)})"
    return f"{node.name}({to_text(node.args[0])})"


def size(node: Node) -> int:
    """Number of nodes of the expression as a tree (shared subtrees counted each time)."""
    if isinstance(node, Call):
        return 1 + sum(size(a) for a in node.args)
    return 1


def depth(node: Node) -> int:
    """Levels of the tree: a terminal alone has depth 1."""
    return node.height if isinstance(node, Call) else 1


def variables(node: Node) -> set[int]:
    if isinstance(node, Var):
        return {node.index}
    if isinstance(node, Call):
        out: set[int] = set()
        for a in node.args:
            out |= variables(a)
        return out
    return set()


# ------------------------------------------------------------------ parsing

_TOKEN = re.compile(
    r"\s*(?:(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op>[-+*(),]))"
)
_VAR = re.compile(r"x(0|[1-9][0-9]{0,5})\Z")


def _tokenize(text: str) -> list[tuple[str, str, int]]:
    tokens = []
    pos = 0
    n = len(text)
    while pos < n:
        if text[pos:].strip() == "":
            break
        m = _TOKEN.match(text, pos)
        if m is None:
            raise ExpressionError(f"unexpected character {text[pos]!r} at {pos}")
        kind = m.lastgroup
        tokens.append((kind, m.group(kind), m.start(kind)))
        pos = m.end()
    return tokens


class _Parser:
    def __init__(self, text: str, n_vars: int | None):
        if not isinstance(text, str):
            raise ExpressionError(f"expression must be a string, got {type(text).__name__}")
        if len(text) > MAX_TEXT:
            raise ExpressionError(f"expression longer than {MAX_TEXT} characters")
        self.text = text
        self.tokens = _tokenize(text)
        self.i = 0
        self.n_vars = n_vars
        self.nesting = 0
        self.interned: dict[Node, Node] = {}

    # Identical subtrees become one object, so the evaluator computes each once.
    def _intern(self, node: Node) -> Node:
        if isinstance(node, Call) and node.height > MAX_NESTING:
            raise ExpressionError(f"expression tree deeper than {MAX_NESTING} levels")
        return self.interned.setdefault(node, node)

    def peek(self):
        return self.tokens[self.i] if self.i < len(self.tokens) else (None, None, len(self.text))

    def take(self, value=None):
        tok = self.peek()
        if tok[0] is None:
            raise ExpressionError(f"unexpected end of expression {self._where()}")
        if value is not None and tok[1] != value:
            raise ExpressionError(f"expected {value!r} at {tok[2]}, got {tok[1]!r}")
        self.i += 1
        return tok

    def _where(self):
        return f"(in {self.text[:60]!r}{'...' if len(self.text) > 60 else ''})"

    def parse(self) -> Node:
        node = self.expr()
        tok = self.peek()
        if tok[0] is not None:
            raise ExpressionError(f"unexpected {tok[1]!r} at {tok[2]} {self._where()}")
        return node

    def _enter(self):
        self.nesting += 1
        if self.nesting > MAX_NESTING:
            raise ExpressionError(f"expression nested deeper than {MAX_NESTING}")

    def expr(self) -> Node:
        node = self.term()
        while self.peek()[1] in ("+", "-"):
            op = self.take()[1]
            node = self._intern(Call(op, (node, self.term())))
        return node

    def term(self) -> Node:
        node = self.unary()
        while self.peek()[1] == "*":
            self.take()
            node = self._intern(Call("*", (node, self.unary())))
        return node

    def unary(self) -> Node:
        kind, value, pos = self.peek()
        if value == "-":
            self.take()
            kind, value, pos = self.take()
            if kind != "num":
                raise ExpressionError(f"'-' must precede a number, got {value!r} at {pos}")
            return self._intern(Const(-float(value)))
        return self.primary()

    def primary(self) -> Node:
        kind, value, pos = self.take()
        if kind == "num":
            return self._intern(Const(float(value)))
        if kind == "op" and value == "(":
            self._enter()
            node = self.expr()
            self.take(")")
            self.nesting -= 1
            return node
        if kind == "name":
            if _VAR.match(value):
                index = int(value[1:])
                if self.n_vars is not None and index >= self.n_vars:
                    raise ExpressionError(f"variable {value} at {pos} out of range (model has {self.n_vars} inputs)")
                return self._intern(Var(index))
            fn = FUNCTIONS.get(value)
            if fn is None or fn.infix:
                raise ExpressionError(f"unknown name {value!r} at {pos}")
            self.take("(")
            self._enter()
            arg = self.expr()
            self.take(")")
            self.nesting -= 1
            return self._intern(Call(value, (arg,)))
        raise ExpressionError(f"unexpected {value!r} at {pos} {self._where()}")


def parse(text: str, n_vars: int | None = None) -> Node:
    """The expression of ``text``; ExpressionError if it is not in the grammar."""
    return _Parser(text, n_vars).parse()


def parse_named(text: str, variables) -> Node:
    """An expression written in named variables (``sign(alpha[k] - alpha[k-1])``), variable i of
    ``variables`` read as x<i>; ExpressionError naming the text and the names when it is not in the grammar."""
    variables = list(variables)
    if not isinstance(text, str):
        raise ExpressionError(f"{text!r} is not a text")
    # Longest name first, so alpha[k-1] is never read as alpha[k] followed by text.
    pattern = re.compile("|".join(re.escape(n) for n in sorted(variables, key=len, reverse=True)))
    coded = pattern.sub(lambda m: f" x{variables.index(m.group(0))} ", text)
    try:
        return parse(coded, n_vars=len(variables))
    except ExpressionError as err:
        raise ExpressionError(f"{text!r}: {err} (the variables are {variables})") from None


# --------------------------------------------------------------- evaluating


def evaluate(node: Node, X: np.ndarray, memo: dict | None = None) -> np.ndarray:
    """Values of the expression on the rows of X (n x n_vars), as float64 (n,).

    ``memo`` (keyed by node identity) lets several expressions share the work
    on common subtrees; results do not depend on it.
    """
    if memo is None:
        memo = {}
    key = id(node)
    hit = memo.get(key)
    if hit is not None:
        return hit[1]
    if isinstance(node, Const):
        out = np.full(X.shape[0], min(max(node.value, -LIMIT), LIMIT), dtype=float)
    elif isinstance(node, Var):
        out = np.clip(np.asarray(X[:, node.index], dtype=float), -LIMIT, LIMIT)
    else:
        args = [evaluate(a, X, memo) for a in node.args]
        out = FUNCTIONS[node.name].impl(*args)
    memo[key] = (node, out)  # keep node alive so its id is not reused
    return out


def to_sympy(node: Node, symbols):
    """The expression as sympy, with ``symbols[i]`` for x<i>."""
    import sympy

    if isinstance(node, Const):
        return sympy.Float(node.value)
    if isinstance(node, Var):
        return symbols[node.index]
    return FUNCTIONS[node.name].to_sympy(*(to_sympy(a, symbols) for a in node.args))


def fold_constants(node: Node, memo: dict | None = None) -> Node:
    """The expression with every variable-free subtree replaced by its value.

    The value is computed by the same function implementations on a
    one-element array, so a folded model differs from the unfolded one by
    rounding at most; a fitted model is folded before its coefficients are
    fitted, so it is consistent with itself.
    """
    if memo is None:
        memo = {}
    key = id(node)
    hit = memo.get(key)
    if hit is not None:
        return hit[1]
    out = node
    if isinstance(node, Call):
        args = tuple(fold_constants(a, memo) for a in node.args)
        if all(isinstance(a, Const) for a in args):
            clipped = (np.array([min(max(a.value, -LIMIT), LIMIT)]) for a in args)  # as evaluate() sees them
            value = FUNCTIONS[node.name].impl(*clipped)[0]
            out = Const(float(value))
        elif args != node.args:
            out = Call(node.name, args)
    memo[key] = (node, out)
    return out
