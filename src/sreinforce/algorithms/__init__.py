"""Training algorithms: REINFORCE (baseline), S-REINFORCE (Algorithm 1 of the paper), PPO."""

from __future__ import annotations


def registry() -> dict[str, type]:
    """algo name -> agent class."""
    from sreinforce.algorithms.ppo import PPO
    from sreinforce.algorithms.reinforce import Reinforce
    agents: dict[str, type] = {"reinforce": Reinforce, "ppo": PPO}
    try:
        from sreinforce.algorithms.s_reinforce import SReinforce
    except ImportError:  # S-REINFORCE not built yet
        return agents
    agents["s-reinforce"] = SReinforce
    from sreinforce.algorithms.s_ppo import SPPO
    agents["s-ppo"] = SPPO
    return agents
