"""Small real policies shared by tests."""

import numpy as np


class RandomPolicy:
    """Uniform over two actions: the 'random policy' baseline of CartPole tests."""

    def sample(self, obs, rng):
        return int(rng.integers(2)), float(np.log(0.5))

    def greedy(self, obs):
        return 0
