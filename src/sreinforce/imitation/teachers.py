"""Teachers: any trained agent seen as a function from an observation batch to action targets.

A teacher gives, for a batch of observations, the probabilities of the discrete actions (or
their logits, where it has them) or the mean action of a continuous policy clipped to the
bounds (the deterministic controller the formula will imitate). Three sources:

- a run directory of ours (``config.json`` + ``model.pt``/``checkpoint.pt``);
- ``sb3:CLASS:model.zip`` (PPO, A2C, SAC, TD3, DQN), loaded with stable-baselines3; VecNormalize
  statistics (``vecnormalize.pkl`` beside the zip, or given) normalise the observations first;
- ``my_pkg.module:fn``: a callable from an (n, d) observation batch to (n, K) probabilities,
  (n,) integer actions or (n, m) mean actions. Importing it runs the user's code, by design.

Loading a zip or a pickle runs code from that file (SB3 and pickle do): load only files you trust.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from sreinforce.algorithms.rollout import clip_action
from sreinforce.envs import make_env
from sreinforce.errors import UserError

SB3_CLASSES = ("PPO", "A2C", "SAC", "TD3", "DQN")
_CALLABLE = re.compile(r"[A-Za-z_][\w.]*:[A-Za-z_]\w*")


@dataclass
class Teacher:
    """A trained policy as targets of observation batches, with the env it was trained on."""

    name: str
    """How the teacher was given (the spec)."""
    env_id: str
    make: Callable[[], gym.Env]
    """Makes a fresh copy of the teacher's environment."""
    _targets: Callable[[np.ndarray], np.ndarray]
    _logits: Callable[[np.ndarray], np.ndarray] | None = None
    _unclipped: Callable[[np.ndarray], np.ndarray] | None = None
    """Box teachers: the action before the teacher's own clipping or squashing (see targets)."""
    info: dict[str, Any] = field(default_factory=dict)
    _q: Callable[[np.ndarray], np.ndarray] | None = None
    """Discrete teachers with Q-values (SB3 DQN): (n, K) Q(s, a) for raw observations."""
    _value: Callable[[np.ndarray], np.ndarray] | None = None
    """Teachers with a state-value critic: (n,) V(s) for raw observations (`viper`)."""
    gamma: float = 0.99
    """The discount the critic was trained with."""
    reward_scale: float = 1.0
    """Factor from env rewards to the critic's scale (reward normalisation)."""

    def __post_init__(self) -> None:
        env = self.make()
        self.observation_space, self.action_space = env.observation_space, env.action_space
        env.close()
        self.discrete = isinstance(self.action_space, gym.spaces.Discrete)

    def targets(self, obs: np.ndarray, kind: str = "probs") -> np.ndarray:
        """(n, K) probabilities or logits (discrete), (n, m) clipped mean actions (Box).

        ``kind='unclipped'`` (Box): the mean action before clipping (PPO, A2C, our runs) or
        before SAC's tanh, mapped as centre + half-range x pre-tanh mean (the same slope at the
        centre); clipping it gives the same sign and saturation as the teacher's action."""
        x = np.atleast_2d(np.asarray(obs, dtype=np.float32))
        if kind == "unclipped" and not self.discrete:
            if self._unclipped is None:
                raise UserError(f"teacher '{self.name}' has no unclipped action; use the "
                                "clipped mean")
            return np.asarray(self._unclipped(x), dtype=np.float64).reshape(len(x), -1)
        if kind == "logits":
            if self._logits is None:
                raise UserError(f"teacher '{self.name}' has no logits; use probability targets")
            return np.asarray(self._logits(x), dtype=np.float64)
        out = np.asarray(self._targets(x), dtype=np.float64)
        if not self.discrete:
            out = clip_action(out.reshape(len(x), -1), self.action_space.low,
                              self.action_space.high)
        return out

    def greedy(self, obs: np.ndarray) -> Any:
        """The teacher's deterministic action for one observation (rollout interface)."""
        t = self.targets(np.asarray(obs)[None])[0]
        return int(np.argmax(t)) if self.discrete else t

    def sample(self, obs: np.ndarray, rng: np.random.Generator) -> tuple[Any, float]:
        return self.greedy(obs), 0.0

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions for a batch of observations (one network call)."""
        t = self.targets(obs)
        return np.argmax(t, axis=1) if self.discrete else t


def load_teacher(spec: str, env_id: str | None = None,
                 vec_normalize: str | None = None) -> Teacher:
    """The teacher named by ``spec`` (see the module docstring); ``env_id`` overrides or, for
    SB3 models and callables, supplies the environment. Bad input raises `UserError`."""
    if spec.startswith("sb3:"):
        return _sb3_teacher(spec, env_id, vec_normalize)
    if vec_normalize is not None:
        raise UserError("--vec-normalize goes with an sb3:CLASS:model.zip teacher")
    path = Path(spec)
    if path.is_dir():
        return _run_teacher(path, env_id)
    if _CALLABLE.fullmatch(spec) and not path.exists():
        return _callable_teacher(spec, env_id)
    raise UserError(f"teacher '{spec}' is not a run directory, sb3:CLASS:model.zip or "
                    "module:function" + ("" if path.exists() else " (no such file or directory)"))


def _check_shapes(teacher_obs: gym.Space, teacher_act: gym.Space, env: gym.Env,
                  what: str, env_id: str) -> None:
    if tuple(teacher_obs.shape) != tuple(env.observation_space.shape):
        raise UserError(f"{what} expects observations of shape {tuple(teacher_obs.shape)}, "
                        f"environment '{env_id}' gives {tuple(env.observation_space.shape)}")
    same = (isinstance(teacher_act, gym.spaces.Discrete)
            and isinstance(env.action_space, gym.spaces.Discrete)
            and teacher_act.n == env.action_space.n) or (
        isinstance(teacher_act, gym.spaces.Box) and isinstance(env.action_space, gym.spaces.Box)
        and teacher_act.shape == env.action_space.shape)
    if not same:
        raise UserError(f"{what} acts in {teacher_act}, environment '{env_id}' in "
                        f"{env.action_space}")


def _run_teacher(run_dir: Path, env_id: str | None) -> Teacher:
    from sreinforce.algorithms import load

    if not (run_dir / "config.json").exists():
        raise UserError(f"teacher '{run_dir}' is a directory without config.json (not a run)")
    agent = load(run_dir)
    if env_id is not None and env_id != agent.config.env:
        raise UserError(f"teacher '{run_dir}' was trained on '{agent.config.env}', not "
                        f"'{env_id}'")
    return teacher_from_agent(agent, name=str(run_dir))


def teacher_from_agent(agent: Any, name: str | None = None) -> Teacher:
    """An agent of ours (REINFORCE family or PPO: anything with ``action_outputs``,
    ``config.env`` and ``make_env``) as a teacher: softmax probabilities / logits, or the
    Gaussian's mean. Observation normalisation (PPO) happens inside ``action_outputs``, so
    the teacher reads raw observations as the formula will."""
    discrete = isinstance(agent.make_env().action_space, gym.spaces.Discrete)

    def targets(x: np.ndarray) -> np.ndarray:
        out = agent.action_outputs(x)
        if not discrete:
            return out
        z = np.exp(out - out.max(axis=1, keepdims=True))
        return z / z.sum(axis=1, keepdims=True)

    value = agent.critic() if hasattr(agent, "critic") else None
    scale = agent.reward_scale() if hasattr(agent, "reward_scale") else 1.0
    return Teacher(name or f"{agent.config.algo} agent", agent.config.env, agent.make_env,
                   targets, agent.action_outputs if discrete else None,
                   None if discrete else agent.action_outputs,
                   info={"kind": "run", "algo": agent.config.algo,
                         "episodes": int(agent.episode)},
                   _value=value, gamma=float(agent.config.gamma), reward_scale=float(scale))


def _sb3_teacher(spec: str, env_id: str | None, vec_normalize: str | None) -> Teacher:
    parts = spec.split(":", 2)
    if len(parts) != 3 or not parts[2]:
        raise UserError(f"teacher '{spec}': write sb3:CLASS:model.zip, CLASS one of "
                        f"{', '.join(c.lower() for c in SB3_CLASSES)}")
    cls_name, zip_path = parts[1].upper(), Path(parts[2])
    if cls_name not in SB3_CLASSES:
        raise UserError(f"unknown sb3 class '{parts[1]}' (valid: "
                        f"{', '.join(c.lower() for c in SB3_CLASSES)})")
    if not zip_path.is_file():
        raise UserError(f"teacher file '{zip_path}' does not exist")
    if env_id is None:
        raise UserError("an sb3 teacher needs --env (a model.zip does not name its environment)")
    try:
        import stable_baselines3 as sb3
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
    except ImportError:
        raise UserError("sb3 teachers need stable-baselines3: pip install "
                        "'sreinforce[sb3]'") from None
    import torch

    env = make_env(env_id)
    try:
        model = getattr(sb3, cls_name).load(str(zip_path), device="cpu")
    except Exception as exc:  # SB3 raises many types for a bad or foreign zip
        raise UserError(f"cannot load '{zip_path}' as sb3 {cls_name}: "
                        f"{type(exc).__name__}: {str(exc).strip().splitlines()[0]}") from None
    _check_shapes(model.observation_space, model.action_space, env, f"teacher '{spec}'", env_id)
    stats_path = Path(vec_normalize) if vec_normalize else zip_path.with_name("vecnormalize.pkl")
    if vec_normalize and not stats_path.is_file():
        raise UserError(f"VecNormalize file '{stats_path}' does not exist")
    norm = None
    if stats_path.is_file():
        try:
            norm = VecNormalize.load(str(stats_path), DummyVecEnv([lambda: make_env(env_id)]))
        except Exception as exc:  # pickle raises many types for a bad file
            raise UserError(f"cannot load VecNormalize statistics '{stats_path}': "
                            f"{type(exc).__name__}") from None
    policy = model.policy
    discrete = isinstance(env.action_space, gym.spaces.Discrete)

    def prepare(x: np.ndarray) -> np.ndarray:
        return norm.normalize_obs(x).astype(np.float32) if norm is not None else x

    def targets(x: np.ndarray) -> np.ndarray:
        x = prepare(x)
        if not discrete:
            return policy.predict(x, deterministic=True)[0]
        with torch.no_grad():
            obs_t = policy.obs_to_tensor(x)[0]
            if cls_name == "DQN":
                q = policy.q_net(obs_t).numpy()
                return np.eye(q.shape[1])[np.argmax(q, axis=1)]
            return policy.get_distribution(obs_t).distribution.probs.numpy()

    def logits(x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            obs_t = policy.obs_to_tensor(prepare(x))[0]
            if cls_name == "DQN":
                return policy.q_net(obs_t).numpy()
            return policy.get_distribution(obs_t).distribution.logits.numpy()

    def unclipped(x: np.ndarray) -> np.ndarray:
        space = env.action_space
        with torch.no_grad():
            obs_t = policy.obs_to_tensor(prepare(x))[0]
            if cls_name == "SAC":
                m = policy.actor.get_action_dist_params(obs_t)[0].numpy()
                return (space.low + space.high) / 2 + (space.high - space.low) / 2 * m
            return policy.get_distribution(obs_t).distribution.mean.numpy()

    def q_values(x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return policy.q_net(policy.obs_to_tensor(prepare(x))[0]).numpy()

    def state_values(x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return policy.predict_values(policy.obs_to_tensor(prepare(x))[0]).numpy()[:, 0]

    scale = 1.0
    if norm is not None and norm.norm_reward:
        scale = 1.0 / float(np.sqrt(norm.ret_rms.var + norm.epsilon))
    return Teacher(spec, env_id, lambda: make_env(env_id), targets,
                   logits if discrete else None,
                   None if discrete or cls_name == "TD3" else unclipped,
                   info={"kind": "sb3", "class": cls_name, "file": str(zip_path),
                         "vec_normalize": str(stats_path) if norm is not None else None},
                   _q=q_values if cls_name == "DQN" else None,
                   _value=state_values if cls_name in ("PPO", "A2C") else None,
                   gamma=float(model.gamma), reward_scale=scale)


def _callable_teacher(spec: str, env_id: str | None) -> Teacher:
    module_name, _, fn_name = spec.partition(":")
    if env_id is None:
        raise UserError("a module:function teacher needs --env")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UserError(f"cannot import module '{module_name}' for teacher '{spec}': "
                        f"{exc}") from None
    fn = getattr(module, fn_name, None)
    if not callable(fn):
        raise UserError(f"module '{module_name}' has no callable '{fn_name}'")
    env = make_env(env_id)
    discrete = isinstance(env.action_space, gym.spaces.Discrete)
    d = env.observation_space.shape[0]
    k = int(env.action_space.n) if discrete else int(env.action_space.shape[0])

    def targets(x: np.ndarray) -> np.ndarray:
        out = np.asarray(fn(x), dtype=np.float64)
        if discrete and out.shape == (len(x),):
            return np.eye(k)[out.astype(np.int64)]
        if out.shape != (len(x), k):
            raise UserError(f"teacher '{spec}' returned shape {out.shape} for {len(x)} "
                            f"observations of {d} values; expected ({len(x)}, {k})"
                            + (f" or ({len(x)},)" if discrete else ""))
        return out

    targets(np.asarray(env.observation_space.sample(), dtype=np.float32)[None])
    return Teacher(spec, env_id, lambda: make_env(env_id), targets,
                   info={"kind": "callable"})
