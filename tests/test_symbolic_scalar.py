import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sreinforce.symbolic.expression import Expression
from sreinforce.symbolic.functions import FUNCTIONS

FORMULAS = [
    "div(s0, s1) + inv(s2) * cos(s0)",
    "log(s1) - sqrt(s2) + exp(s0)",
    "min(s0, s1) * max(s1, s2) - sin(s2)",
    "0.52 - 2*s2 - 0.595*s3 + s0/s1",
]
edge = st.sampled_from([0.0, 1e-3, -1e-3, 1.0001e-3, -9.999e-4, 1e308, -1e308, 60.0])
value = st.one_of(st.floats(-1e6, 1e6, allow_nan=False), edge)


@settings(max_examples=300, deadline=None)
@given(st.lists(value, min_size=4, max_size=4))
def test_scalar_twin_matches_vector_evaluator(x):
    for text in FORMULAS:
        e = Expression.parse(text, n_features=4)
        vec = e.evaluate(np.array([x]))[0]
        sca = e.scalar()(x)
        if np.isnan(vec):
            assert np.isnan(sca), text
        else:
            assert sca == vec or abs(sca - vec) <= 1e-12 * max(1.0, abs(vec)), (text, x, sca, vec)


def test_every_primitive_has_a_scalar_twin():
    from sreinforce.symbolic.functions import SCALAR_TEMPLATES
    assert set(SCALAR_TEMPLATES) == set(FUNCTIONS)
