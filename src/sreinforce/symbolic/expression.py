"""`Expression`: a fitted formula as a tree, with one evaluator and exact exports.

Importing this module needs only numpy: sympy is imported inside `sympy()`, `latex()` and
`parse()`, and no engine (pyoperon, gplearn) or torch is ever imported here, so a formula runs
wherever numpy does. Protected semantics come from `functions.FUNCTIONS` only.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from sreinforce.symbolic.functions import (
    FUNCTIONS,
    SCALAR_NAMESPACE,
    SCALAR_TEMPLATES,
    implementations,
)

FORMAT_VERSION = 1
"""Version of the JSON produced by `Expression.to_json`."""


@dataclass(frozen=True)
class Const:
    """A numeric constant (float64)."""

    value: float


@dataclass(frozen=True)
class Var:
    """Input column ``index`` of X."""

    index: int


@dataclass(frozen=True)
class Call:
    """A primitive from `FUNCTIONS` applied to its arguments."""

    op: str
    args: tuple[Node, ...]


Node = Const | Var | Call

_PRECEDENCE = {"+": 1, "-": 1, "*": 2, "/": 2}


def default_names(n_features: int) -> list[str]:
    """The default variable names ``s0 .. s{d-1}`` (s for state)."""
    return [f"s{i}" for i in range(n_features)]


def _check_node(node: Node, n_features: int) -> None:
    if isinstance(node, Const):
        if not math.isfinite(node.value):
            raise ValueError(f"expression constant must be finite, got {node.value!r}")
    elif isinstance(node, Var):
        if not 0 <= node.index < n_features:
            raise ValueError(f"variable index {node.index} outside 0..{n_features - 1}")
    elif isinstance(node, Call):
        prim = FUNCTIONS.get(node.op)
        if prim is None:
            raise ValueError(f"unknown function {node.op!r}; valid: {', '.join(sorted(FUNCTIONS))}")
        if len(node.args) != prim.arity:
            raise ValueError(f"{node.op} takes {prim.arity} argument(s), got {len(node.args)}")
        for arg in node.args:
            _check_node(arg, n_features)
    else:
        raise TypeError(f"not an expression node: {node!r}")


@dataclass(frozen=True)
class Expression:
    """A formula over named inputs; `evaluate` defines its value, every export reproduces it."""

    root: Node
    variable_names: tuple[str, ...]

    def __init__(self, root: Node, variable_names: Any) -> None:
        names = tuple(str(n) for n in variable_names)
        if len(set(names)) != len(names):
            raise ValueError(f"variable names must be unique, got {list(names)}")
        _check_node(root, len(names))
        object.__setattr__(self, "root", root)
        object.__setattr__(self, "variable_names", names)

    @property
    def n_features(self) -> int:
        return len(self.variable_names)

    @property
    def complexity(self) -> int:
        """Number of nodes in the tree."""
        return _count(self.root)

    # ---------------------------------------------------------------- evaluation
    def evaluate(self, X: Any, semantics: str = "protected") -> np.ndarray | float:
        """Value on X of shape (n, d) -> (n,) float64, or on one observation (d,) -> float.

        ``semantics='dsp'`` evaluates ``div``, ``inv``, ``log``, ``sqrt``, ``exp`` unprotected
        (see `functions.implementations`)."""
        impls = implementations(semantics)
        arr = np.asarray(X, dtype=np.float64)
        single = arr.ndim == 1
        if single:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != self.n_features:
            raise ValueError(
                f"X must have shape (n, {self.n_features}) or ({self.n_features},), "
                f"got {np.shape(X)}"
            )
        with np.errstate(all="ignore"):
            out = np.broadcast_to(_eval(self.root, arr, impls),
                                  (arr.shape[0],)).astype(np.float64)
        return float(out[0]) if single else out

    __call__ = evaluate

    def scalar(self) -> Any:
        """A compiled function of one observation (a sequence of floats) -> float, using
        Python's ``math``: the same rules as `evaluate`, ~50x faster per call in rollouts."""
        body = _scalar_expr(self.root)
        namespace = dict(SCALAR_NAMESPACE)
        exec(f"def _f(x):\n    return float({body})\n", namespace)  # noqa: S102 - our own tree
        return namespace["_f"]

    # ---------------------------------------------------------------- display
    def __str__(self) -> str:
        """Readable infix with constants folded (`simplify.fold_constants`), 6 digits."""
        from sreinforce.symbolic.simplify import fold_constants

        return _infix(fold_constants(self.root), self.variable_names)[0]

    def __repr__(self) -> str:
        return f"Expression({str(self)!r})"

    def sympy(self, simplify: bool = False) -> Any:
        """The sympy expression; unsimplified it evaluates exactly like `evaluate`."""
        import sympy as sp

        symbols = [sp.Symbol(n) for n in self.variable_names]
        expr = _to_sympy(self.root, sp, symbols)
        return sp.simplify(expr) if simplify else expr

    def latex(self, simplify: bool = False) -> str:
        """LaTeX of `sympy()`; protected operators show as piecewise cases."""
        import sympy as sp

        return sp.latex(self.sympy(simplify=simplify))

    def python(self, name: str = "f") -> str:
        """Source of a standalone numpy function ``name(X)`` that reproduces `evaluate`."""
        if not name.isidentifier():
            raise ValueError(f"function name must be a Python identifier, got {name!r}")
        used = sorted(_ops(self.root))
        helpers = "\n\n".join(FUNCTIONS[op].source for op in used)
        body = _python_expr(self.root)
        d = self.n_features
        doc = str(self).replace("\\", "\\\\").replace('"""', "'''")
        return (
            "import numpy as np\n\n\n"
            + (helpers + "\n\n" if helpers else "")
            + f"def {name}(X):\n"
            f'    """{doc}\n\n'
            f"    X: array of shape (n, {d}) -> (n,), or one observation ({d},) -> float.\n"
            f"    Inputs: {', '.join(self.variable_names)}.\n"
            '    """\n'
            "    X = np.asarray(X, dtype=np.float64)\n"
            "    single = X.ndim == 1\n"
            "    if single:\n"
            "        X = X[None, :]\n"
            f"    if X.ndim != 2 or X.shape[1] != {d}:\n"
            f"        raise ValueError('X must have {d} columns')\n"
            "    with np.errstate(all='ignore'):\n"
            f"        out = np.broadcast_to({body}, (X.shape[0],)).astype(np.float64)\n"
            "    return float(out[0]) if single else out\n"
        )

    # ---------------------------------------------------------------- JSON
    def to_json(self) -> dict[str, Any]:
        """Plain-JSON form; floats round-trip exactly through `json.dumps`/`json.loads`."""
        return {
            "format_version": FORMAT_VERSION,
            "variable_names": list(self.variable_names),
            "tree": _node_to_json(self.root),
            "infix": str(self),
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Expression:
        """Inverse of `to_json`; raises ValueError on an unknown format or a malformed tree."""
        if not isinstance(data, dict) or data.get("format_version") != FORMAT_VERSION:
            raise ValueError(
                f"expected an Expression JSON object with format_version {FORMAT_VERSION}"
            )
        return cls(_node_from_json(data["tree"]), data["variable_names"])

    # ---------------------------------------------------------------- parsing
    @classmethod
    def parse(
        cls,
        text: str,
        variable_names: list[str] | None = None,
        n_features: int | None = None,
    ) -> Expression:
        """Build an Expression from an infix string (read by sympy).

        Variables are ``s0 .. s{d-1}`` unless ``variable_names`` is given; d is
        ``len(variable_names)``, else ``n_features``, else one more than the largest index used.
        ``a/b`` means the protected `div`; ``sqrt``, ``log``, ``exp`` and the names in
        `FUNCTIONS` (``div(a, b)``, ``inv(x)``, ``min``, ``max``...) are understood.
        """
        import sympy as sp
        from sympy.parsing.sympy_parser import parse_expr

        if variable_names is None:
            used = [int(m) for m in re.findall(r"\bs(\d+)\b", text)]
            d = n_features if n_features is not None else (max(used) + 1 if used else 0)
            names = default_names(d)
        else:
            names = list(variable_names)
            if n_features is not None and n_features != len(names):
                raise ValueError(
                    f"n_features={n_features} but {len(names)} variable_names were given"
                )
        local: dict[str, Any] = {n: sp.Symbol(n) for n in names}
        for op in ("add", "sub", "mul", "div", "inv", "neg"):
            local[op] = sp.Function(op)
        local.update(min=sp.Min, max=sp.Max)
        try:
            expr = parse_expr(text, local_dict=local)
        except Exception as exc:  # sympy raises many types for bad text
            raise ValueError(f"cannot parse expression {text!r}: {exc}") from exc
        index = {sp.Symbol(n): i for i, n in enumerate(names)}
        return cls(_from_sympy(expr, sp, index), names)


# -------------------------------------------------------------------- tree helpers
def _count(node: Node) -> int:
    if isinstance(node, Call):
        return 1 + sum(_count(a) for a in node.args)
    return 1


def _ops(node: Node) -> set[str]:
    if isinstance(node, Call):
        return {node.op}.union(*(_ops(a) for a in node.args))
    return set()


def _eval(node: Node, X: np.ndarray, impls: dict[str, Any]) -> np.ndarray:
    if isinstance(node, Const):
        return np.full(X.shape[0], node.value)
    if isinstance(node, Var):
        return X[:, node.index]
    return impls[node.op](*(_eval(a, X, impls) for a in node.args))


def _scalar_expr(node: Node) -> str:
    if isinstance(node, Const):
        return repr(float(node.value))
    if isinstance(node, Var):
        return f"x[{node.index}]"
    return SCALAR_TEMPLATES[node.op].format(*(_scalar_expr(a) for a in node.args))


def _python_expr(node: Node) -> str:
    if isinstance(node, Const):
        return repr(float(node.value))
    if isinstance(node, Var):
        return f"X[:, {node.index}]"
    return f"_{node.op}({', '.join(_python_expr(a) for a in node.args)})"


def _to_sympy(node: Node, sp: Any, symbols: list[Any]) -> Any:
    if isinstance(node, Const):
        return sp.Float(node.value)
    if isinstance(node, Var):
        return symbols[node.index]
    return FUNCTIONS[node.op].sympy(sp, *(_to_sympy(a, sp, symbols) for a in node.args))


def _node_to_json(node: Node) -> dict[str, Any]:
    if isinstance(node, Const):
        return {"const": float(node.value)}
    if isinstance(node, Var):
        return {"var": int(node.index)}
    return {"op": node.op, "args": [_node_to_json(a) for a in node.args]}


def _node_from_json(data: Any) -> Node:
    if not isinstance(data, dict):
        raise ValueError(f"malformed expression node {data!r}")
    if "const" in data:
        return Const(float(data["const"]))
    if "var" in data:
        return Var(int(data["var"]))
    if "op" in data:
        return Call(str(data["op"]), tuple(_node_from_json(a) for a in data.get("args", [])))
    raise ValueError(f"malformed expression node {data!r}")


def _fmt_const(value: float) -> str:
    return f"{value:.6g}"


def _infix(node: Node, names: tuple[str, ...]) -> tuple[str, int]:
    """Readable infix and its precedence (4 = atom); display only, constants to 6 digits."""
    if isinstance(node, Const):
        text = _fmt_const(node.value)
        return text, (3 if text.startswith("-") else 4)
    if isinstance(node, Var):
        return names[node.index], 4
    prim = FUNCTIONS[node.op]
    args = [_infix(a, names) for a in node.args]
    if node.op == "neg":
        inner, prec = args[0]
        return ("-" + (inner if prec >= 2 and not inner.startswith("-") else f"({inner})")), 3
    if node.op == "inv":
        inner, prec = args[0]
        return "1/" + (inner if prec == 4 else f"({inner})"), 2
    if prim.infix is None:
        return f"{node.op}({', '.join(a for a, _ in args)})", 4
    level = _PRECEDENCE[prim.infix]
    (left, lp), (right, rp) = args
    if lp < level:
        left = f"({left})"
    if prim.infix in "+-":
        if rp == 1 and prim.infix == "-":
            right = f"({right})"
        elif right.startswith("-"):
            flipped = "-" if prim.infix == "+" else "+"
            return f"{left} {flipped} {right[1:]}", 1
        return f"{left} {prim.infix} {right}", 1
    if lp == 3 and left.startswith("-") and not isinstance(node.args[0], Const):
        left = f"({left})"
    if rp <= level or right.startswith("-"):
        right = f"({right})"
    return f"{left}{prim.infix}{right}", 2


# -------------------------------------------------------------------- sympy -> tree
def _fold(op: str, nodes: list[Node]) -> Node:
    acc = nodes[0]
    for nxt in nodes[1:]:
        acc = Call(op, (acc, nxt))
    return acc


def _from_sympy(expr: Any, sp: Any, index: dict[Any, int]) -> Node:
    if expr.is_Symbol:
        if expr not in index:
            raise ValueError(
                f"unknown variable {expr.name!r}; known: {', '.join(s.name for s in index)}"
            )
        return Var(index[expr])
    if expr.is_Number:
        return Const(float(expr))
    if expr.is_Add:
        terms = list(expr.args)
        acc = _from_sympy(terms[0], sp, index)
        for term in terms[1:]:
            if term.could_extract_minus_sign():
                acc = Call("sub", (acc, _from_sympy(-term, sp, index)))
            else:
                acc = Call("add", (acc, _from_sympy(term, sp, index)))
        return acc
    if expr.is_Mul:
        num, den = [], []
        coeff, factors = expr.as_coeff_mul()
        for f in factors:
            if f.is_Pow and f.exp.is_Number and f.exp < 0:
                den.append(_from_sympy(f.base ** (-f.exp), sp, index))
            else:
                num.append(_from_sympy(f, sp, index))
        negate = coeff == -1 and bool(num)
        if coeff != 1 and not negate:
            num.insert(0, Const(float(coeff)))
        top = _fold("mul", num) if num else Const(1.0)
        if negate:
            top = Call("neg", (top,))
        return Call("div", (top, _fold("mul", den))) if den else top
    if expr.is_Pow:
        base, exp = expr.base, expr.exp
        if exp.is_Integer and exp > 0:
            return _fold("mul", [_from_sympy(base, sp, index)] * int(exp))
        if exp.is_Integer and exp < 0:
            return Call("div", (Const(1.0), _from_sympy(base ** (-exp), sp, index)))
        if exp == sp.Rational(1, 2):
            inner = base.args[0] if isinstance(base, sp.Abs) else base
            return Call("sqrt", (_from_sympy(inner, sp, index),))
        raise ValueError(f"unsupported power {expr}: only integer powers and sqrt")
    if isinstance(expr, (sp.Min, sp.Max)):
        op = "min" if isinstance(expr, sp.Min) else "max"
        return _fold(op, [_from_sympy(a, sp, index) for a in expr.args])
    name = {sp.cos: "cos", sp.sin: "sin", sp.exp: "exp", sp.log: "log"}.get(expr.func)
    if name is None and isinstance(expr.func, sp.core.function.UndefinedFunction):
        name = expr.func.__name__
    if name in FUNCTIONS:
        args = tuple(_from_sympy(a, sp, index) for a in expr.args)
        if len(args) != FUNCTIONS[name].arity:
            raise ValueError(f"{name} takes {FUNCTIONS[name].arity} argument(s), got {len(args)}")
        return Call(name, args)
    raise ValueError(
        f"unsupported expression part {expr}; functions: {', '.join(sorted(FUNCTIONS))}"
    )
