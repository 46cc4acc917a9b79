"""Expression: one evaluator, and exports (python, JSON, sympy) that reproduce it exactly."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from sreinforce.symbolic import FUNCTIONS, Expression
from sreinforce.symbolic.expression import Call, Const, Var

D = 4
# Values at, just inside and just outside every protected point, plus the exp clip.
SPECIAL = [0.0, -0.0, 0.001, -0.001, 0.000999, -0.000999, 0.001001, -0.001001, 1e-300,
           49.9, 50.0, 51.0, 1.0, -1.0]
values = st.one_of(st.sampled_from(SPECIAL), st.floats(-100, 100, allow_nan=False))
rows = st.lists(st.lists(values, min_size=D, max_size=D), min_size=1, max_size=8)

FIXED = [
    "0.52 - 2*s2 - 0.595*s3",
    "div(s0, s1) + inv(s2)*cos(s3)",
    "div(s0, s1 - 0.001) + inv(s2 + s3)",
    "-s0 + sqrt(s1)*log(s2) + exp(s3)",
    "max(s0, min(s1, s2 - s3)) + sin(s0)",
    "log(div(s0, s1)) - sqrt(inv(s3))",
    "exp(s0*s1) + neg(s2)",
]


def close(a, b, rtol=1e-9):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    assert np.array_equal(np.isnan(a), np.isnan(b))
    ok = ~np.isnan(a)
    scale = np.maximum(1.0, np.maximum(np.abs(a[ok]), np.abs(b[ok])))
    assert np.all(np.abs(a[ok] - b[ok]) <= rtol * scale), (a, b)


def run_python(expr, X):
    ns: dict = {}
    exec(expr.python("policy"), ns)
    return ns["policy"](X)


def run_sympy(expr, X):
    f = sp.lambdify(sp.symbols(list(expr.variable_names)), expr.sympy(), "numpy")
    with np.errstate(all="ignore"):
        out = f(*np.asarray(X, dtype=float).T)
    return np.broadcast_to(np.asarray(out, dtype=float), (len(X),))


def nodes(depth=3):
    leaf = st.one_of(
        st.builds(Var, st.integers(0, D - 1)),
        st.builds(Const, st.sampled_from([0.0, 0.001, -0.5, 2.0, 1e-4, 3.25])),
    )

    def extend(children):
        return st.one_of(
            *[
                st.builds(lambda args, n=name: Call(n, tuple(args)),
                          st.lists(children, min_size=p.arity, max_size=p.arity))
                for name, p in FUNCTIONS.items()
            ]
        )

    return st.recursive(leaf, extend, max_leaves=8)


@settings(max_examples=60, deadline=None)
@given(rows, st.sampled_from(FIXED))
def test_exports_agree_on_fixed_formulas(X, text):
    X = np.array(X)
    e = Expression.parse(text, n_features=D)
    ref = e.evaluate(X)
    close(run_python(e, X), ref)
    close(Expression.from_json(json.loads(json.dumps(e.to_json()))).evaluate(X), ref, rtol=0)
    close(run_sympy(e, X), ref)


@settings(max_examples=80, deadline=None)
@given(rows, nodes())
def test_exports_agree_on_random_trees(X, root):
    X = np.array(X)
    e = Expression(root, [f"s{i}" for i in range(D)])
    ref = e.evaluate(X)
    close(run_python(e, X), ref, rtol=1e-12)
    back = Expression.from_json(json.loads(json.dumps(e.to_json())))
    assert back == e
    close(back.evaluate(X), ref, rtol=0)
    assert pickle.loads(pickle.dumps(e)) == e


def test_protected_semantics_numbers():
    x = np.array([[0.0, 0.0005], [2.0, 4.0], [-0.002, 1.0]])
    assert list(Expression.parse("div(s0, s1)").evaluate(x)) == [1.0, 0.5, -0.002]
    assert list(Expression.parse("inv(s1)", n_features=2).evaluate(x)) == [0.0, 0.25, 1.0]
    assert Expression.parse("log(s0)").evaluate(np.array([[0.0005]]))[0] == 0.0
    assert Expression.parse("log(s0)").evaluate(np.array([-np.e])) == pytest.approx(1.0)
    assert Expression.parse("sqrt(s0)").evaluate(np.array([-4.0])) == 2.0
    assert Expression.parse("exp(s0)").evaluate(np.array([1000.0])) == np.exp(50.0)


def test_parse_str_and_single_observation():
    e = Expression.parse("0.52 - 2*s2 - 0.595*s3")
    assert str(e) == "0.52 - 2*s2 - 0.595*s3"
    assert e.variable_names == ("s0", "s1", "s2", "s3")
    assert e.complexity == 9
    v = e.evaluate([0.0, 0.0, 0.1, -1.0])
    assert isinstance(v, float) and v == pytest.approx(0.52 - 0.2 + 0.595, rel=1e-15)
    cart = ["cart_position", "cart_velocity"]
    named = Expression.parse("1 - cart_velocity/2", variable_names=cart)
    assert str(named) == "1 - cart_velocity/2"  # our parser keeps the tree as written
    assert named.evaluate(np.array([[0.0, 4.0]]))[0] == pytest.approx(-1.0)
    assert "cart_velocity" in named.python()
    assert "\\begin{cases}" in Expression.parse("s0/s1").latex()


@pytest.mark.parametrize(
    ("text", "kwargs", "match"),
    [
        ("s0 + q", {}, "unknown variable"),
        ("s0**s1", {}, "only integer powers"),
        ("tan(s0)", {}, "unknown function"),
        ("s0 +", {}, "expected a number"),
        ("s0", {"variable_names": ["a"], "n_features": 2}, "n_features"),
    ],
)
def test_parse_errors(text, kwargs, match):
    with pytest.raises(ValueError, match=match):
        Expression.parse(text, **kwargs)


def test_json_is_plain_and_checked():
    e = Expression.parse("div(s0, 0.1234567890123456789) + cos(s1)")
    d = e.to_json()
    assert d["format_version"] == 1 and json.loads(json.dumps(d)) == d
    assert Expression.from_json(d).root == e.root
    with pytest.raises(ValueError, match="format_version"):
        Expression.from_json({"tree": d["tree"]})
    with pytest.raises(ValueError, match="unknown function"):
        Expression.from_json({**d, "tree": {"op": "tan", "args": [{"var": 0}]}})
    with pytest.raises(ValueError, match="outside"):
        Expression.from_json({**d, "tree": {"var": 7}})
    with pytest.raises(ValueError, match="shape"):
        e.evaluate(np.zeros((3, 5)))


def test_expression_module_needs_numpy_only():
    code = (
        "import sys, json\n"
        "sys.modules['torch'] = None\n"
        "import sreinforce.symbolic.expression as m\n"
        "bad = [k for k in ('torch', 'pyoperon', 'gplearn', 'sklearn', 'sympy') "
        "if sys.modules.get(k) is not None]\n"
        "assert not bad, bad\n"
        "d = {'format_version': 1, 'variable_names': ['s0', 's1'], 'tree': "
        "{'op': 'div', 'args': [{'var': 0}, {'var': 1}]}}\n"
        "print(m.Expression.from_json(d).evaluate([[1.0, 4.0], [1.0, 0.0]]).tolist())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[0.25, 1.0]"


def test_latex_of_protected_operators_nested_over_min_max_and_cos_agrees_with_evaluate():
    """The guarded cases, assembled from their parts (functions._cases), print and lambdify to
    the values `evaluate` gives, with guards nested inside guards."""
    import numpy as np
    import sympy as sp

    e = Expression.parse("inv(min(cos(s0), s1) - inv(max(s1, cos(s0)))) + log(s0 / s1)")
    text = e.latex()
    assert text.count("\\begin{cases}") >= 4 and "0.001" in text  # one per guard at least
    f = sp.lambdify(sp.symbols("s0 s1"), e.sympy(), "numpy")
    X = np.array([[0.3, 2.0], [-1.2, 0.5], [2.0, -0.7]])
    np.testing.assert_allclose([f(*x) for x in X], e.evaluate(X), rtol=1e-12)
