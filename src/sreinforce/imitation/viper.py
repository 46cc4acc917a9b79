"""VIPER-style state weights (Bastani, Pu, Solar-Lezama 2018) for discrete-action teachers.

VIPER fits its student on states resampled in proportion to l(s) = V(s) - min_a Q(s, a), which
for a greedy teacher is max_a Q(s, a) - min_a Q(s, a): how much a wrong action costs there. A
state where every action is as good counts little; one where a wrong action loses the episode
counts much. The Q-values come from the teacher:

- a teacher with Q-values (an SB3 DQN) gives them directly;
- a teacher with a state-value critic (our PPO runs, SB3 PPO / A2C) gets them by one-step
  lookahead, Q(s, a) = r(s, a) x reward_scale + gamma x (1 - terminated) x V(s'), on copies of
  the environment at s. The episode is replayed from its reset seed and stored actions to reach
  each s (the same states as the rollout: the environments are deterministic given the seed),
  and each action is tried on a ``copy.deepcopy`` of the environment. Environments that cannot
  be copied (Box2D's LunarLander) need a Q teacher.

The weights are on the teacher's own value scale (normalised rewards for a PPO run trained
with reward normalisation, hence ``reward_scale``); only their ratios matter.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from sreinforce.algorithms.rollout import Trajectory
from sreinforce.errors import UserError
from sreinforce.imitation.teachers import Teacher


def check_viper(teacher: Teacher) -> None:
    """Raise `UserError` unless VIPER weights can be computed for ``teacher``."""
    if not teacher.discrete:
        raise UserError("--weights viper needs a discrete-action teacher (VIPER's l(s) is "
                        "defined over a finite action set)")
    if teacher._q is None and teacher._value is None:
        raise UserError(f"--weights viper needs a teacher with a critic (Q-values or a state "
                        f"value); teacher '{teacher.name}' has neither")


def viper_weights(teacher: Teacher, env: Any, trajectories: Sequence[Trajectory],
                  seeds: Sequence[int]) -> np.ndarray:
    """l(s) = max_a Q(s,a) - min_a Q(s,a) for every state of ``trajectories`` (stacked in
    order); ``seeds`` are the env seeds the trajectories were reset with."""
    check_viper(teacher)
    states = np.concatenate([t.obs for t in trajectories]).astype(np.float64)
    if teacher._q is not None:
        q = np.asarray(teacher._q(states.astype(np.float32)), dtype=np.float64)
    else:
        q = np.concatenate([_lookahead(teacher, env, t, s)
                            for t, s in zip(trajectories, seeds, strict=True)])
    return q.max(axis=1) - q.min(axis=1)


def _copy_generator(g: np.random.Generator) -> np.random.Generator:
    """An independent generator in ``g``'s state (what deepcopy gives, at a fifth of its cost;
    only the bit generator's seed sequence, which stepping an env never reads, differs)."""
    bits = type(g.bit_generator)(0)
    bits.state = g.bit_generator.state
    return np.random.Generator(bits)


def copy_env(env: Any) -> Any:
    """``copy.deepcopy(env)``: the same copy, with the numpy generators of the env, its
    wrappers and its spaces copied through their state first (the generators were most of a
    deepcopy of a classic-control env: 410 -> 210 us for CartPole-v1)."""
    memo: dict[int, Any] = {}
    layer = env
    while layer is not None:
        for value in vars(layer).values():
            g = getattr(value, "_np_random", None) if isinstance(value, gym.Space) else value
            if type(g) is np.random.Generator and id(g) not in memo:
                try:
                    memo[id(g)] = _copy_generator(g)
                except Exception:  # noqa: BLE001 - an exotic bit generator: deepcopy it
                    pass
        layer = getattr(layer, "env", None)
    return copy.deepcopy(env, memo)


def _lookahead(teacher: Teacher, env: Any, traj: Trajectory, seed: int) -> np.ndarray:
    """(T, K) one-step-lookahead Q-values along one replayed episode."""
    k = int(teacher.action_space.n)
    env.reset(seed=int(seed))
    rewards = np.zeros((len(traj.actions), k))
    alive = np.zeros((len(traj.actions), k))
    nexts = []
    for t, action in enumerate(traj.actions):
        for a in range(k):
            try:
                trial = copy_env(env)
            except Exception as exc:  # Box2D worlds and other native state cannot be copied
                raise UserError(f"--weights viper: environment '{teacher.env_id}' cannot be "
                                f"copied for lookahead ({type(exc).__name__}); use a teacher "
                                "with Q-values (sb3:dqn:...)") from None
            obs, r, terminated, _, _ = trial.step(a)
            rewards[t, a], alive[t, a] = r, 0.0 if terminated else 1.0
            nexts.append(obs)
        env.step(int(action))
    v = np.asarray(teacher._value(np.asarray(nexts, dtype=np.float32)), dtype=np.float64)
    return (rewards * teacher.reward_scale
            + teacher.gamma * alive * v.reshape(len(traj.actions), k))
