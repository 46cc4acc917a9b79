"""A formula parser that cannot execute anything: a tokenizer and a recursive-descent parser
that build `Expression` nodes directly. No ``eval``, no ``exec``, no sympy on the text.

Grammar (Python's precedence for the operators it has)::

    expr   := term (("+" | "-") term)*
    term   := unary (("*" | "/") unary)*
    unary  := ("-" | "+") unary | power
    power  := atom ("**" | "^") exponent       # exponent: an integer literal, |n| <= 16
            | atom
    atom   := NUMBER | VARIABLE | FUNCTION "(" expr ("," expr)* ")" | "(" expr ")"

- Numbers: ``12``, ``0.5``, ``.5``, ``5.``, ``1e-3``; finite only (``inf``/``nan`` are names
  and refused).
- Variables: ``s0 .. s{d-1}``, or the declared ``variable_names``.
- Functions: the names in `FUNCTIONS` with their arity (``div(a, b)``, ``inv(x)``...);
  ``min``/``max`` take two or more arguments (folded left).
- ``a/b`` is the protected `div`, ``-x`` is `neg` (``-2`` is the constant -2), ``x**n`` is
  ``x*x*...`` (n > 0), ``div(1, x**-n)`` (n < 0) or the constant 1 (n = 0).

Nothing is reordered or folded: ``s0/s1*s2`` stays ``mul(div(s0, s1), s2)`` and ``2*s2*3``
stays ``mul(mul(2, s2), 3)``. The old sympy-based parser canonicalised both (the values differ
only where a protected operator is at its guard, |denominator| <= 0.001); tests/test_parser.py
states the comparison on a corpus of fitted formulas.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from sreinforce.errors import UserError
from sreinforce.symbolic.functions import FUNCTIONS
from sreinforce.symbolic.nodes import Call, Const, Node, Var

MAX_LENGTH = 20_000
"""Longest formula text accepted, in characters."""

MAX_DEPTH = 100
"""Deepest tree accepted, and deepest nesting of parentheses and calls."""

MAX_POWER = 16
"""Largest |n| of an integer power ``x**n``."""

_TOKEN = re.compile(
    r"\s*(?:"
    r"(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op>\*\*|[-+*/^(),])"
    r")"
)
_DEFAULT_VAR = re.compile(r"s(0|[1-9]\d*)\Z")


class FormulaError(UserError):
    """The one error the parser raises: what is wrong and where."""


@dataclass(frozen=True)
class _Tok:
    kind: str  # "num", "name", "op", "end"
    text: str
    pos: int


def tokenize(text: str) -> list[_Tok]:
    """The tokens of ``text``, ending with an "end" token; FormulaError on anything else."""
    if not isinstance(text, str):
        raise FormulaError(f"a formula must be a string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise FormulaError(f"formula is {len(text)} characters long; the limit is {MAX_LENGTH}")
    tokens, pos, end = [], 0, len(text.rstrip())
    while pos < end:
        m = _TOKEN.match(text, pos)
        if m is None or m.lastgroup is None:
            where = len(text[:pos]) + len(text[pos:]) - len(text[pos:].lstrip())
            raise FormulaError(f"unexpected character {text[where]!r} at position {where} "
                               f"in formula {_short(text)}")
        kind = m.lastgroup
        tokens.append(_Tok(kind, m.group(kind), m.start(kind)))
        pos = m.end()
    tokens.append(_Tok("end", "", len(text)))
    return tokens


def _short(text: str) -> str:
    return repr(text if len(text) <= 60 else text[:57] + "...")


class _Parser:
    """Recursive descent over the tokens; every method returns (node, depth)."""

    def __init__(self, text: str, names: list[str]) -> None:
        self.text = text
        self.tokens = tokenize(text)
        self.i = 0
        self.index = {n: k for k, n in enumerate(names)}
        self.names = names

    # --- helpers ---------------------------------------------------------------------------
    def peek(self) -> _Tok:
        return self.tokens[self.i]

    def take(self) -> _Tok:
        tok = self.tokens[self.i]
        self.i += 1
        return tok

    def fail(self, message: str, tok: _Tok | None = None) -> FormulaError:
        tok = tok or self.peek()
        where = "the end" if tok.kind == "end" else f"position {tok.pos}"
        return FormulaError(f"{message} at {where} of formula {_short(self.text)}")

    def expect(self, op: str) -> None:
        tok = self.take()
        if tok.kind != "op" or tok.text != op:
            found = "the end" if tok.kind == "end" else repr(tok.text)
            raise self.fail(f"expected {op!r}, found {found}", tok)

    def deep(self, depth: int) -> int:
        if depth > MAX_DEPTH:
            raise self.fail(f"formula nests deeper than {MAX_DEPTH} levels")
        return depth

    def is_op(self, *ops: str) -> bool:
        tok = self.peek()
        return tok.kind == "op" and tok.text in ops

    # --- grammar ---------------------------------------------------------------------------
    def parse(self) -> Node:
        node, _ = self.expr(0)
        if self.peek().kind != "end":
            raise self.fail(f"unexpected {self.peek().text!r}")
        return node

    def expr(self, level: int) -> tuple[Node, int]:
        node, depth = self.term(level)
        while self.is_op("+", "-"):
            op = "add" if self.take().text == "+" else "sub"
            right, rd = self.term(level)
            node, depth = Call(op, (node, right)), self.deep(max(depth, rd) + 1)
        return node, depth

    def term(self, level: int) -> tuple[Node, int]:
        node, depth = self.unary(level)
        while self.is_op("*", "/"):
            op = "mul" if self.take().text == "*" else "div"
            right, rd = self.unary(level)
            node, depth = Call(op, (node, right)), self.deep(max(depth, rd) + 1)
        return node, depth

    def unary(self, level: int) -> tuple[Node, int]:
        negate = 0
        while self.is_op("+", "-"):  # a loop, not recursion: "----x" costs no stack
            negate += self.take().text == "-"
        node, depth = self.power(level)
        if isinstance(node, Const) and negate:
            return Const(-node.value if negate % 2 else node.value), depth
        for _ in range(negate):
            node, depth = Call("neg", (node,)), self.deep(depth + 1)
        return node, depth

    def power(self, level: int) -> tuple[Node, int]:
        base, depth = self.atom(level)
        if not self.is_op("**", "^"):
            return base, depth
        self.take()
        sign = 1
        while self.is_op("-", "+"):
            sign *= -1 if self.take().text == "-" else 1
        tok = self.take()
        if tok.kind != "num" or not re.fullmatch(r"\d+", tok.text):
            raise self.fail("only integer powers are supported (x**2, x**-1); "
                            "use sqrt(x) or exp/log", tok)
        n = sign * int(tok.text)
        if abs(n) > MAX_POWER:
            raise self.fail(f"power {n} is outside -{MAX_POWER}..{MAX_POWER}", tok)
        if n == 0:
            return Const(1.0), 1
        node = base
        for _ in range(abs(n) - 1):
            node, depth = Call("mul", (node, base)), self.deep(depth + 1)
        if n < 0:
            node, depth = Call("div", (Const(1.0), node)), self.deep(depth + 1)
        return node, depth

    def atom(self, level: int) -> tuple[Node, int]:
        self.deep(level)
        tok = self.take()
        if tok.kind == "num":
            value = float(tok.text)
            if not math.isfinite(value):
                raise self.fail(f"number {tok.text} is not finite", tok)
            return Const(value), 1
        if tok.kind == "op" and tok.text == "(":
            node, depth = self.expr(level + 1)
            self.expect(")")
            return node, depth
        if tok.kind == "name":
            if self.is_op("("):
                return self.call(tok, level)
            if tok.text in self.index:
                return Var(self.index[tok.text]), 1
            if tok.text in FUNCTIONS:
                raise self.fail(f"function {tok.text!r} needs arguments in parentheses", tok)
            known = ", ".join(self.names) if len(self.names) <= 12 else (
                f"{', '.join(self.names[:12])}, ...")
            raise self.fail(f"unknown variable {tok.text!r} (known: {known or 'none'})", tok)
        found = "the end" if tok.kind == "end" else repr(tok.text)
        raise self.fail(f"expected a number, variable, function or '(', found {found}", tok)

    def call(self, name: _Tok, level: int) -> tuple[Node, int]:
        prim = FUNCTIONS.get(name.text)
        if prim is None:
            raise self.fail(f"unknown function {name.text!r}; valid: "
                            f"{', '.join(sorted(FUNCTIONS))}", name)
        self.expect("(")
        args, depths = [], []
        while True:
            node, depth = self.expr(level + 1)
            args.append(node)
            depths.append(depth)
            if not self.is_op(","):
                break
            self.take()
        self.expect(")")
        variadic = name.text in ("min", "max") and len(args) >= 2
        if len(args) != prim.arity and not variadic:
            raise self.fail(f"{name.text} takes {prim.arity} argument(s), got {len(args)}", name)
        if variadic:
            node, depth = args[0], depths[0]
            for arg, d in zip(args[1:], depths[1:], strict=True):
                node, depth = Call(name.text, (node, arg)), self.deep(max(depth, d) + 1)
            return node, depth
        return Call(name.text, tuple(args)), self.deep(max(depths) + 1)


def used_default_width(text: str) -> int:
    """One more than the largest ``sN`` in ``text`` (0 if none), read from its tokens."""
    width = 0
    for tok in tokenize(text):
        if tok.kind == "name" and _DEFAULT_VAR.match(tok.text):
            width = max(width, int(tok.text[1:]) + 1)
    return width


def parse_node(text: str, names: list[str]) -> Node:
    """The tree of ``text`` over ``names``; FormulaError on anything that is not a formula."""
    return _Parser(text, names).parse()
