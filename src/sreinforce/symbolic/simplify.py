"""Constant folding for display: ``-0.452704*(0.492255*s0)`` -> ``-0.222846*s0``.

Folding keeps the order of the terms and only rewrites what both semantics (protected and DSP's
unprotected, `functions.implementations`) evaluate the same way:

- a call whose arguments are all constants becomes its value, when both semantics give the same
  finite number (``log(-2)`` stays: protected it is ``log 2``, unprotected NaN);
- ``c1*(c2*x)``, ``(c1*x)*c2``, ``-(c*x)``, ``(c1*x)/c2`` (``|c2| > 0.001``, where the protected
  division is the plain one) become one coefficient times ``x``; a coefficient 1 disappears;
- in a chain of ``+``/``-``, terms ``c*x`` with the same subtree ``x`` merge into one
  ``(sum of c)*x`` at the first one's place, and the constants into one at the first
  constant's place (``0.27*s4 + 2.54*s4`` -> ``2.81*s4``; ``s0 + 1 + s1 - 0.5`` ->
  ``s0 + 0.5 + s1``).

Only reassociation changes the value, by rounding: tests/test_imitation_fold.py checks the folded
tree against the original within 1e-9 relative + 1e-12 absolute. Exports keep the fitted tree
(policy.json stores it at full precision); only the printed text is folded.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sreinforce.symbolic.functions import PROTECT_EPS, implementations
from sreinforce.symbolic.nodes import Call, Const, Node


def fold_constants(node: Node) -> Node:
    """The folded tree of ``node`` (bottom up; see the module docstring for the rules)."""
    if not isinstance(node, Call):
        return node
    args = tuple(fold_constants(a) for a in node.args)
    if all(isinstance(a, Const) for a in args):
        value = _constant_value(node.op, [a.value for a in args])
        if value is not None:
            return Const(value)
        return Call(node.op, args)
    op = node.op
    if op == "mul":
        return _fold_mul(args[0], args[1])
    if op == "neg":
        c, rest = _coefficient(args[0])
        if c is not None:
            return _scaled(-c, rest)
    if op == "div" and isinstance(args[1], Const) and abs(args[1].value) > PROTECT_EPS:
        c, rest = _coefficient(args[0])
        if c is not None:
            return _scaled(c / args[1].value, rest)
    if op in ("add", "sub"):
        return _fold_sum(op, args[0], args[1])
    return Call(op, args)


def _constant_value(op: str, values: list[float]) -> float | None:
    """The value of ``op(values)`` if protected and unprotected agree on a finite number."""
    arrays = [np.array([v]) for v in values]
    with np.errstate(all="ignore"):
        a = float(implementations("protected")[op](*arrays)[0])
        b = float(implementations("dsp")[op](*arrays)[0])
    return a if math.isfinite(a) and a == b else None


def _coefficient(node: Node) -> tuple[float | None, Node]:
    """(c, x) when node is ``c*x``, ``x*c`` or ``-x`` (c = -1); (None, node) otherwise."""
    if isinstance(node, Call) and node.op == "mul":
        a, b = node.args
        if isinstance(a, Const) and not isinstance(b, Const):
            return a.value, b
        if isinstance(b, Const) and not isinstance(a, Const):
            return b.value, a
    if isinstance(node, Call) and node.op == "neg":
        return -1.0, node.args[0]
    return None, node


def _scaled(c: float, x: Node) -> Node:
    """``c*x``, written ``x`` when c == 1 and ``-x`` when c == -1."""
    if c == 1.0:
        return x
    if c == -1.0:
        return Call("neg", (x,))
    return Call("mul", (Const(c), x))


def _fold_mul(a: Node, b: Node) -> Node:
    if isinstance(a, Const) or isinstance(b, Const):
        c, x = (a.value, b) if isinstance(a, Const) else (b.value, a)
        inner, rest = _coefficient(x)
        if inner is not None:
            return _scaled(c * inner, rest)
        if c == 1.0:
            return x
        return Call("mul", (a, b))
    return Call("mul", (a, b))


def _terms(node: Node, sign: float, out: list[tuple[float, Node]]) -> None:
    """The signed terms of a chain of ``add``/``sub``, left to right."""
    if isinstance(node, Call) and node.op in ("add", "sub"):
        _terms(node.args[0], sign, out)
        _terms(node.args[1], sign if node.op == "add" else -sign, out)
    else:
        out.append((sign, node))


def _fold_sum(op: str, a: Node, b: Node) -> Node:
    """Merge like terms (same subtree) and the constants of a sum, at their first position."""
    terms: list[tuple[float, Node]] = []
    _terms(Call(op, (a, b)), 1.0, terms)
    merged: list[list[Any]] = []  # [coefficient, subtree or None for the constant]
    where: dict[Node, int] = {}
    merges = 0
    for sign, term in terms:
        if isinstance(term, Const):
            key, coef, rest = None, sign * term.value, None
        else:
            c, rest = _coefficient(term)
            key, coef = rest, sign * (1.0 if c is None else c)
        if key in where:
            merged[where[key]][0] += coef
            merges += 1
        else:
            where[key] = len(merged)
            merged.append([coef, rest])
    if not merges:
        return Call(op, (a, b))
    acc: Node | None = None
    for coef, rest in merged:
        if acc is None:
            acc = Const(coef) if rest is None else _scaled(coef, rest)
            continue
        magnitude = Const(abs(coef)) if rest is None else _scaled(abs(coef), rest)
        acc = Call("add" if coef >= 0 else "sub", (acc, magnitude))
    return acc
