"""REINFORCE (Williams 1992) as in Section 3 of the paper: L_mc, Adam, one update per episode."""

from __future__ import annotations

from sreinforce.algorithms.base import Agent


class Reinforce(Agent):
    """Vanilla policy gradient with rewards-to-go; the baseline column of Table 2.

    >>> agent = Reinforce("CartPole-v0", seed=0, lr=3e-4)
    >>> agent.learn(episodes=10, out=None, progress=False).episode
    10
    """

    algo = "reinforce"
