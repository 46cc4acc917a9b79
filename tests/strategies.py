"""Hypothesis strategies: random formula trees over every primitive."""

from hypothesis import strategies as st

from sreinforce.symbolic.expression import Call, Const, Var
from sreinforce.symbolic.functions import FUNCTIONS

N_FEATURES = 4
INPUT_BOUND = 100.0  # the documented input range of the no-NaN guarantee (docs/symbolic.md)

_leaves = st.one_of(st.builds(Var, st.integers(0, N_FEATURES - 1)),
                    st.builds(Const, st.floats(-10, 10, allow_nan=False)))


def _extend(children):
    return st.one_of(*[st.builds(lambda args, op=name: Call(op, tuple(args)),
                                 st.lists(children, min_size=p.arity, max_size=p.arity))
                       for name, p in FUNCTIONS.items()])


trees = st.recursive(_leaves, _extend, max_leaves=12)
inputs = st.lists(st.lists(st.floats(-INPUT_BOUND, INPUT_BOUND, allow_nan=False),
                           min_size=N_FEATURES, max_size=N_FEATURES), min_size=1, max_size=20)
