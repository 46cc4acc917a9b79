"""Property tests: formulas never produce NaN/inf on the documented range, and any formula,
however bad, gives a valid policy. 300 random formulas here; benchmarks/bench_fuzz.py runs
>= 10^5 (formula, input) cases."""

import json
import types

import gymnasium as gym
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import N_FEATURES, inputs, trees

from sreinforce.policies.symbolic import SymbolicPolicy
from sreinforce.symbolic.expression import Expression

NAMES = [f"s{i}" for i in range(N_FEATURES)]


@settings(max_examples=300, deadline=None)
@given(trees, inputs)
def test_random_formulas_are_finite_on_documented_range(tree, xs):
    e = Expression(tree, NAMES)
    assert np.isfinite(e.evaluate(np.array(xs))).all(), str(e)


@settings(max_examples=150, deadline=None)
@given(st.lists(trees, min_size=2, max_size=2), inputs,
       st.floats(-1e300, 1e300, allow_nan=False))
def test_any_formula_gives_valid_distributions_and_gaussians(pair, xs, scale):
    obs = np.array(xs) * (1.0 if abs(scale) < 1 else 1e6)  # also far outside the range
    exprs = [Expression(t, NAMES) for t in pair]
    disc = SymbolicPolicy(dict(zip(["pi(a0)", "pi(a1)"], exprs, strict=True)), True, 3)
    p = disc.probs(obs)
    assert np.isfinite(p).all() and (p > 0).all()
    np.testing.assert_allclose(p.sum(1), 1.0, rtol=1e-12)
    assert np.isfinite(disc.log_prob(obs, np.zeros(len(obs), int))).all()
    gauss = SymbolicPolicy(dict(zip(["mu(a0)", "sigma(a0)"], exprs, strict=True)), False, 1,
                           std_floor=0.01)
    mean, std = gauss.gaussian(obs)
    assert np.isfinite(mean).all() and (std >= 0.01).all() and np.isfinite(std).all()


@settings(max_examples=60, deadline=None)
@given(trees, inputs)
def test_json_and_python_exports_equal_the_object(tree, xs):
    pol = SymbolicPolicy({"pi(a0)": Expression(tree, NAMES)}, True, 2)
    again = SymbolicPolicy.from_json(json.loads(json.dumps(pol.to_json())))
    module = types.ModuleType("exported")
    exec(pol.python(), module.__dict__)
    obs = np.array(xs)
    np.testing.assert_array_equal(again.probs(obs), pol.probs(obs))
    np.testing.assert_allclose(module.probs(obs), pol.probs(obs), rtol=1e-12, atol=0)


def test_policy_from_formulas_rejects_wrong_count():
    import pytest
    with pytest.raises(ValueError, match="need 1 or 2 formulas"):
        SymbolicPolicy.from_formulas(["s0", "s1", "s2"], gym.spaces.Discrete(2))
