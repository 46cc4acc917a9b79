"""Constant folding for display keeps the values (hypothesis) and prints the issue's examples."""

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sreinforce.symbolic.expression import Call, Const, Expression, Var
from sreinforce.symbolic.functions import FUNCTIONS, PROTECT_EPS
from sreinforce.symbolic.simplify import fold_constants

D = 4
NAMES = [f"s{i}" for i in range(D)]
_leaves = st.one_of(st.builds(Var, st.integers(0, D - 1)),
                    st.builds(Const, st.floats(-3, 3, allow_nan=False)))
_trees = st.recursive(_leaves, lambda kids: st.one_of(*[
    st.builds(lambda args, op=name: Call(op, tuple(args)),
              st.lists(kids, min_size=p.arity, max_size=p.arity))
    for name, p in FUNCTIONS.items()]), max_leaves=10)
_inputs = st.lists(st.lists(st.floats(-5, 5, allow_nan=False), min_size=D, max_size=D),
                   min_size=1, max_size=10)


def _subtrees(node):
    yield node
    if isinstance(node, Call):
        for a in node.args:
            yield from _subtrees(a)


def _value(node, X):
    return Expression(node, NAMES).evaluate(X)


@settings(max_examples=300, deadline=None)
@given(_trees, _inputs)
def test_folded_equals_unfolded_under_protected_semantics(tree, xs):
    X = np.asarray(xs)
    # The claim is about rounding: keep every intermediate value in a moderate range and every
    # protected operator's argument away from its threshold (where rounding could flip a branch).
    for node in _subtrees(tree):
        assume(np.all(np.abs(_value(node, X)) < 1e4))
        if isinstance(node, Call) and node.op in ("div", "inv", "log"):
            arg = _value(node.args[-1], X)
            assume(np.all(np.abs(np.abs(arg) - PROTECT_EPS) > 1e-6))
    folded = fold_constants(tree)
    np.testing.assert_allclose(_value(folded, X), _value(tree, X), rtol=1e-9, atol=1e-12)


def test_all_constant_calls_fold_only_where_both_semantics_agree():
    assert fold_constants(Call("log", (Const(-2.0),))) == Call("log", (Const(-2.0),))
    assert fold_constants(Call("mul", (Const(2.0), Call("cos", (Const(0.0),))))) == Const(2.0)
    assert fold_constants(Call("div", (Var(0), Const(0.0005)))) == \
        Call("div", (Var(0), Const(0.0005)))  # protected division by ~0 is 1, not x/c


def _mul(a, b):
    return Call("mul", (a, b))


def test_the_issues_examples_print_folded_in_term_order():
    s = Var
    e = Expression(Call("add", (_mul(Const(0.270316), s(4)), _mul(Const(2.53738), s(4)))),
                   [f"s{i}" for i in range(8)])
    assert str(e) == "2.8077*s4"
    assert str(Expression(_mul(Const(-0.452704), _mul(Const(0.492255), s(0))), NAMES)) == \
        "-0.222846*s0"
    assert str(Expression(Call("div", (_mul(Const(-1.61903), s(3)), Const(1.16391))), NAMES)) \
        == "-1.39103*s3"
    readme = Call("sub", (Call("sub", (Const(0.52), _mul(Const(2.0), s(2)))),
                          _mul(Const(0.595), s(3))))
    assert str(Expression(readme, NAMES)) == "0.52 - 2*s2 - 0.595*s3"
    chain = Call("add", (Call("add", (_mul(Const(1.4), s(2)), _mul(Const(0.7), s(1)))),
                         _mul(Const(0.9), s(2))))
    assert str(Expression(chain, NAMES)) == "2.3*s2 + 0.7*s1"
    # the tree (what policy.json stores) keeps the fitted constants
    assert Expression(chain, NAMES).to_json()["tree"]["args"][1]["args"][0] == {"const": 0.9}
