"""Environment construction: any gymnasium id with a Discrete or 1-D Box action space."""

from __future__ import annotations

import difflib
import importlib
import re
import warnings
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from sreinforce.errors import UserError

# Narrow filters: by message, never a blanket DeprecationWarning filter.
_WARNING_FILTERS = (
    r".*The environment .* is out of date.*",
    r".*builtin type Swig.* has no __module__ attribute.*",
    r".*builtin type swigvarlink has no __module__ attribute.*",
)


def quiet_env_warnings() -> None:
    """Silence gymnasium's version nags and box2d's SWIG import warnings, by message only."""
    for pattern in _WARNING_FILTERS:
        warnings.filterwarnings("ignore", message=pattern)


def _import_module_of(env_id: str) -> str:
    """``my_pkg.envs:MyEnv-v0`` imports ``my_pkg.envs`` (which registers the id); returns the id."""
    if ":" not in env_id:
        return env_id
    module, _, name = env_id.partition(":")
    try:
        importlib.import_module(module)
    except ImportError as exc:
        raise UserError(f"cannot import module '{module}' for environment '{env_id}': "
                        f"{exc}") from None
    return name


def run_env(env_id: str, env_kwargs: dict[str, Any] | None = None, max_episode_steps: int = 0,
            render_mode: str | None = None) -> gym.Env:
    """The env of a run: its id, kwargs and step limit (0 = the env's own)."""
    kwargs = dict(env_kwargs or {})
    if max_episode_steps:
        kwargs["max_episode_steps"] = max_episode_steps
    return make_env(env_id, env_kwargs=kwargs, render_mode=render_mode)


def make_env(env_id: str, seed: int | None = None,
             env_kwargs: dict[str, Any] | None = None,
             render_mode: str | None = None) -> gym.Env:
    """Make and check a gymnasium environment.

    Raises ``UserError`` for unknown ids (with a close-match suggestion) and for spaces the
    policies cannot handle. ``seed`` seeds ``reset`` and the action space.
    """
    quiet_env_warnings()
    name = _import_module_of(env_id)
    if name not in gym.registry:
        match = difflib.get_close_matches(name, list(gym.registry), n=1)
        hint = f" (did you mean {match[0]}?)" if match else ""
        if re.fullmatch(r"LunarLanderContinuous-v[012]", name):
            hint = " (gymnasium 1.x has LunarLanderContinuous-v3)"
        raise UserError(f"unknown environment '{name}'{hint}")
    try:
        env = gym.make(name, disable_env_checker=True, render_mode=render_mode,
                       **(env_kwargs or {}))
    except TypeError as exc:
        raise UserError(f"bad --env-kwargs for '{name}': {exc}") from None
    except gym.error.Error as exc:
        raise UserError(f"cannot make environment '{name}': {exc}") from None
    check_spaces(env, name)
    if seed is not None:
        env.reset(seed=seed)
        env.action_space.seed(seed)
    return env


def check_spaces(env: gym.Env, name: str) -> None:
    """Accept a flat Box observation and a Discrete or 1-D Box action space."""
    obs, act = env.observation_space, env.action_space
    if not (isinstance(obs, gym.spaces.Box) and len(obs.shape) == 1):
        raise UserError(
            f"environment '{name}' has observation space {obs}: only flat (1-D) Box observations "
            "are supported; wrap it with gymnasium.wrappers.FlattenObservation")
    if isinstance(act, gym.spaces.Discrete):
        if act.start != 0:
            raise UserError(f"environment '{name}' has Discrete(start={act.start}): only start=0")
        return
    if isinstance(act, gym.spaces.Box) and len(act.shape) == 1:
        if not (np.all(np.isfinite(act.low)) and np.all(np.isfinite(act.high))):
            raise UserError(f"environment '{name}' has an unbounded Box action space {act}")
        return
    raise UserError(
        f"environment '{name}' has action space {act}: only Discrete and 1-D Box are supported")


@dataclass(frozen=True)
class Space:
    """What the policies need to know of an env: obs_dim, and n_actions (Discrete) or act_dim
    with the bounds (Box)."""

    obs_dim: int
    discrete: bool
    n_actions: int | None = None
    act_dim: int | None = None
    low: tuple[float, ...] | None = None
    high: tuple[float, ...] | None = None

    @property
    def n(self) -> int:
        """The policy's output width: actions (Discrete) or action dimensions (Box)."""
        return self.n_actions if self.discrete else self.act_dim

    def to_dict(self) -> dict[str, Any]:
        """The ``space`` record of config.json."""
        if self.discrete:
            return {"obs_dim": self.obs_dim, "discrete": True, "n_actions": self.n_actions}
        return {"obs_dim": self.obs_dim, "discrete": False, "act_dim": self.act_dim,
                "low": list(self.low), "high": list(self.high)}


def space_info(env: gym.Env) -> Space:
    """The env's :class:`Space` (its spaces checked by :func:`check_spaces` already)."""
    act = env.action_space
    obs_dim = int(env.observation_space.shape[0])
    if isinstance(act, gym.spaces.Discrete):
        return Space(obs_dim, True, n_actions=int(act.n))
    return Space(obs_dim, False, act_dim=int(act.shape[0]),
                 low=tuple(act.low.astype(np.float64).tolist()),
                 high=tuple(act.high.astype(np.float64).tolist()))
