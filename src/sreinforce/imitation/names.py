"""Readable observation names of the classic-control and box2d environments (``--env-names``).

From gymnasium's documentation of each environment's observation space; other environments
keep ``s0 .. s{d-1}``.
"""

from __future__ import annotations

from sreinforce.policies.symbolic import SymbolicPolicy
from sreinforce.symbolic.expression import Expression

_LUNAR = ("x", "y", "vx", "vy", "angle", "ang_vel", "left_leg", "right_leg")
OBSERVATION_NAMES: dict[str, tuple[str, ...]] = {
    "CartPole": ("x", "x_dot", "theta", "theta_dot"),
    "Acrobot": ("cos1", "sin1", "cos2", "sin2", "theta1_dot", "theta2_dot"),
    "Pendulum": ("cos_theta", "sin_theta", "theta_dot"),
    "MountainCar": ("position", "velocity"),
    "MountainCarContinuous": ("position", "velocity"),
    "LunarLander": _LUNAR,
    "LunarLanderContinuous": _LUNAR,
}


def observation_names(env_id: str, n_features: int) -> list[str] | None:
    """The names for ``env_id`` (any version), or None where unknown or of another width."""
    names = OBSERVATION_NAMES.get(env_id.rpartition(":")[2].split("-v")[0])
    return list(names) if names is not None and len(names) == n_features else None


def renamed(policy: SymbolicPolicy, names: list[str]) -> SymbolicPolicy:
    """The same policy with its formulas' inputs called ``names`` (values unchanged)."""
    exprs = {k: Expression(e.root, names) for k, e in policy.expressions.items()}
    return SymbolicPolicy(exprs, policy.discrete, policy.n, outputs=policy.outputs,
                          prob_rule=policy.prob_rule, prob_eps=policy.prob_eps,
                          std_floor=policy.std_floor, low=policy.low.tolist(),
                          high=policy.high.tolist(), semantics=policy.semantics)
