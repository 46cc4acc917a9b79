"""The formula parser: it builds trees, never runs code, and keeps the old parser's values.

The old parser (sympy's ``parse_expr``, which evals its input) is kept below only as the
reference of the contract test, and only ever sees our own corpus of fitted formulas.
"""

import builtins
from pathlib import Path

import numpy as np
import pytest

from sreinforce.symbolic.expression import Call, Const, Expression, FormulaError, Var
from sreinforce.symbolic.parser import MAX_DEPTH, MAX_LENGTH

CORPUS = [line for line in (Path(__file__).parent / "data" / "fitted_formulas.txt")
          .read_text().splitlines() if line and not line.startswith("#")]


def _old_parse(text, n_features):
    """Today's parser before this change: sympy's parse_expr, then sympy -> tree."""
    import sympy as sp
    from sympy.parsing.sympy_parser import parse_expr

    names = [f"s{i}" for i in range(n_features)]
    local = {n: sp.Symbol(n) for n in names}
    for op in ("add", "sub", "mul", "div", "inv", "neg"):
        local[op] = sp.Function(op)
    local.update(min=sp.Min, max=sp.Max)
    expr = parse_expr(text, local_dict=local)
    index = {sp.Symbol(n): i for i, n in enumerate(names)}
    return Expression(_from_sympy(expr, sp, index), names)


def _fold(op, nodes):
    acc = nodes[0]
    for nxt in nodes[1:]:
        acc = Call(op, (acc, nxt))
    return acc


def _from_sympy(expr, sp, index):
    if expr.is_Symbol:
        return Var(index[expr])
    if expr.is_Number:
        return Const(float(expr))
    if expr.is_Add:
        acc = _from_sympy(expr.args[0], sp, index)
        for term in expr.args[1:]:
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
    if expr.is_Pow and expr.exp.is_Integer:
        n = int(expr.exp)
        base = _from_sympy(expr.base, sp, index)
        return _fold("mul", [base] * n) if n > 0 else Call("div", (
            Const(1.0), _fold("mul", [base] * -n)))
    if isinstance(expr, (sp.Min, sp.Max)):
        op = "min" if isinstance(expr, sp.Min) else "max"
        return _fold(op, [_from_sympy(a, sp, index) for a in expr.args])
    name = {sp.cos: "cos", sp.sin: "sin", sp.exp: "exp", sp.log: "log"}.get(expr.func)
    if name is None:
        name = expr.func.__name__
    return Call(name, tuple(_from_sympy(a, sp, index) for a in expr.args))


def _guard_margin(node, X):
    """Per row, the smallest |argument| of any protected div/inv/log in the tree (inf if none)."""
    from sreinforce.symbolic.expression import _eval
    from sreinforce.symbolic.functions import implementations

    if not isinstance(node, Call):
        return np.full(len(X), np.inf)
    margin = np.min([_guard_margin(a, X) for a in node.args], axis=0)
    if node.op in ("div", "inv", "log"):
        guarded = node.args[1] if node.op == "div" else node.args[0]
        with np.errstate(all="ignore"):
            margin = np.minimum(margin, np.abs(_eval(guarded, X, implementations("protected"))))
    return margin


@pytest.fixture
def sentinel(monkeypatch):
    """A builtin that counts its calls: any formula that reaches eval would call it."""
    calls = []
    monkeypatch.setattr(builtins, "sreinforce_sentinel", lambda *a: calls.append(a) or 1,
                        raising=False)
    return calls


def test_contract_with_the_old_parser_on_fitted_formulas():
    """Same values as the old sympy parser on every fitted formula wherever no protected
    operator is at its guard (|arg| > 0.001 in both trees); the trees differ only where sympy
    reordered or folded (s0/s1*s2, 2*s2*3)."""
    rng = np.random.default_rng(0)
    assert len(CORPUS) >= 60
    same_tree = 0
    for text in CORPUS:
        d = 8
        new, old = Expression.parse(text, n_features=d), _old_parse(text, d)
        X = rng.normal(size=(400, d))
        ok = (_guard_margin(new.root, X) > 2e-3) & (_guard_margin(old.root, X) > 2e-3)
        assert ok.mean() > 0.9, text
        np.testing.assert_allclose(new.evaluate(X)[ok], old.evaluate(X)[ok], rtol=1e-9,
                                   atol=1e-12, err_msg=text)
        same_tree += new.root == old.root
    assert 0 < same_tree < len(CORPUS)  # the corpus holds canonicalised and untouched formulas


@pytest.mark.parametrize(("text", "new", "old"), [
    ("s0/s1*s2", "mul(div(s0,s1),s2)", "div(mul(s0,s2),s1)"),
    ("2*s2*3", "mul(mul(2,s2),3)", "mul(6,s2)"),
])
def test_the_stated_differences(text, new, old):
    def prefix(node):
        if isinstance(node, Const):
            return f"{node.value:g}"
        if isinstance(node, Var):
            return f"s{node.index}"
        return f"{node.op}({','.join(prefix(a) for a in node.args)})"

    assert prefix(Expression.parse(text, n_features=3).root) == new
    assert prefix(_old_parse(text, 3).root) == old
    X = np.array([[1.0, 0.0005, 2.0]])  # |s1| <= 0.001: protected division decides
    assert Expression.parse(text, n_features=3).evaluate(X)[0] != _old_parse(text, 3).evaluate(
        X)[0] or text == "2*s2*3"


def test_the_old_parser_executed_code_and_the_new_one_does_not(sentinel):
    _old_parse("s0 + __import__('builtins').sreinforce_sentinel()", 1)
    assert len(sentinel) == 1  # the sentinel detects execution
    for text in ["sreinforce_sentinel()", "__import__('builtins').sreinforce_sentinel()",
                 "s0 + sreinforce_sentinel()",
                 "__import__('os').system('echo pwned')", "s0 + __import__('os')",
                 "(lambda: sreinforce_sentinel())()", "s0.__class__", "[s0 for s0 in (1,)]",
                 "cos(s0).__globals__", "exec('1')", "s0; sreinforce_sentinel()",
                 "s0 if sreinforce_sentinel() else s1", "getattr(s0, 'x')"]:
        with pytest.raises(FormulaError):
            Expression.parse(text, n_features=2)
    assert len(sentinel) == 1


@pytest.mark.parametrize(("text", "match"), [
    ("s0 +", "expected a number"),
    ("s0 + q", "unknown variable 'q'"),
    ("tan(s0)", "unknown function 'tan'"),
    ("div(s0)", "div takes 2 argument"),
    ("s0**s1", "only integer powers"),
    ("s0**0.5", "only integer powers"),
    ("s0**99", "outside -16..16"),
    ("(s0", "expected ')'"),
    ("s0)", "unexpected ')'"),
    ("1e999*s0", "not finite"),
    ("inf", "unknown variable 'inf'"),
    ("nan + s0", "unknown variable 'nan'"),
    ("s0 $ s1", "unexpected character '$'"),
    ("cos", "needs arguments"),
    ("", "expected a number"),
    ("s0 s1", "unexpected 's1'"),
])
def test_bad_formulas_raise_one_error_type_naming_the_problem(text, match):
    with pytest.raises(FormulaError) as info:
        Expression.parse(text, n_features=2)
    assert match in str(info.value) and "\n" not in str(info.value)


def test_limits_on_length_and_depth():
    with pytest.raises(FormulaError, match=f"limit is {MAX_LENGTH}"):
        Expression.parse("s0+" * (MAX_LENGTH // 3) + "s0000")
    with pytest.raises(FormulaError, match=f"deeper than {MAX_DEPTH}"):
        Expression.parse("(" * (MAX_DEPTH + 1) + "s0" + ")" * (MAX_DEPTH + 1))
    with pytest.raises(FormulaError, match=f"deeper than {MAX_DEPTH}"):
        Expression.parse("+".join(["s0"] * (MAX_DEPTH + 2)))
    with pytest.raises(FormulaError, match=f"deeper than {MAX_DEPTH}"):
        Expression.parse("-" * (MAX_DEPTH + 1) + "s0")
    deep = "cos(" * 50 + "s0" + ")" * 50
    assert Expression.parse(deep).complexity == 51


def test_grammar_numbers():
    x = np.array([[2.0, 3.0, 5.0]])
    for text, value in [("s0 + s1*s2", 17.0), ("(s0 + s1)*s2", 25.0), ("-s0**2", -4.0),
                        ("2**3", 8.0), ("s0^2", 4.0), ("s1**-1", 1 / 3), ("s0**0", 1.0),
                        ("-(-s0)", 2.0), ("+s0", 2.0), ("1.5e1 - .5 + 5.", 19.5),
                        ("min(s2, s0, s1)", 2.0), ("max(s0, s1, s2)", 5.0),
                        ("div(s2, s0) - s2/s0", 0.0), ("s2 - s1 - s0", 0.0),
                        ("s2/s0/s0", 1.25), ("exp(log(s2))", 5.0), ("sqrt(s0*s0)", 2.0)]:
        assert Expression.parse(text, n_features=3).evaluate(x)[0] == pytest.approx(value), text
    assert Expression.parse("-2").root == Const(-2.0)
    assert Expression.parse("-s0").root == Call("neg", (Var(0),))


def test_declared_names_and_default_width():
    e = Expression.parse("1 - cart_velocity/2", variable_names=["cart_position", "cart_velocity"])
    assert e.evaluate([0.0, 4.0]) == -1.0
    assert Expression.parse("s3 + 1").n_features == 4
    assert Expression.parse("0.5").n_features == 0
    for names in (["a b"], ["lambda"], ["x", "x"], "s0", [1]):
        with pytest.raises(FormulaError):
            Expression.parse("1", variable_names=names)


def test_printed_formulas_parse_back_to_the_same_values():
    rng = np.random.default_rng(1)
    for text in CORPUS:
        e = Expression.parse(text, n_features=8)
        back = Expression.parse(str(e), n_features=8)
        X = rng.normal(size=(100, 8))
        ok = (_guard_margin(e.root, X) > 2e-3) & (_guard_margin(back.root, X) > 2e-3)
        # printing folds constants and rounds them to 6 digits, so a value that cancels
        # large terms is only as exact as the terms: the tolerance scales with them
        value = e.evaluate(X)[ok]
        scale = max(1.0, float(np.abs(value).max())) if value.size else 1.0
        np.testing.assert_allclose(back.evaluate(X)[ok], value, rtol=1e-4, atol=1e-5 * scale)
