"""The one-state probability path of SymbolicPolicy (rollouts) equals normalise, bit for bit."""

import numpy as np
import pytest

from sreinforce.policies.symbolic import SymbolicPolicy
from sreinforce.symbolic.expression import Expression


@pytest.mark.parametrize("outputs", ["remainder", "all"])
@pytest.mark.parametrize("rule", ["clip", "paper"])
def test_one_state_probabilities_equal_the_batch_rules(outputs, rule):
    rng = np.random.default_rng(0)
    for k in range(2, 10):  # 10 actions go through the batch path, the others do not
        m = k - 1 if outputs == "remainder" else k
        exprs = {f"pi(a{i})": Expression.parse(f"s{i}", n_features=10) for i in range(m)}
        policy = SymbolicPolicy(exprs, True, k, outputs=outputs, prob_rule=rule)
        for _ in range(300):
            obs = rng.normal(scale=rng.choice([0.01, 0.3, 1.0, 5.0]), size=10)
            if rng.random() < 0.2:
                obs[rng.integers(m)] = rng.choice([np.nan, np.inf, -np.inf, 0.0, 1e-3, 1.0])
            one = policy._probs_one(obs)
            assert np.array_equal(one, policy.normalise(policy._one(obs))[0]), (k, obs)
            assert policy.greedy(obs) == int(np.argmax(policy.probs(obs)))
            a, logp = policy.sample(obs, np.random.default_rng(1))
            assert logp == pytest.approx(float(policy.log_prob(obs, [a])[0]), abs=1e-12)
