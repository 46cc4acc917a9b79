"""Train the SB3 teachers of results/distill/ (rl-baselines3-zoo hyperparameters, seed 0).

    nice -n 10 python results/distill/train_teachers.py [--minutes M] [ENV_ID ...]

Writes results/distill/teachers/<env>/model.zip (+ vecnormalize.pkl where the zoo normalises)
and seconds.json (training wall time on this machine). One torch thread. ``--minutes M`` stops
a training after M minutes of wall time (a time-bounded teacher; seconds.json says how many
timesteps it got).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

OUT = Path(__file__).resolve().parent / "teachers"


def lin(x0: float):
    return lambda progress: progress * x0


TEACHERS = {
    "CartPole-v1": ("PPO", 100_000, dict(n_envs=8, normalize=False), dict(
        n_steps=32, batch_size=256, gae_lambda=0.8, gamma=0.98, n_epochs=20, ent_coef=0.0,
        learning_rate=lin(0.001), clip_range=lin(0.2))),
    "Pendulum-v1": ("SAC", 20_000, dict(n_envs=1, normalize=False), dict(learning_rate=1e-3)),
    "MountainCarContinuous-v0": ("SAC", 50_000, dict(n_envs=1, normalize=False), dict(
        learning_rate=3e-4, buffer_size=50_000, batch_size=512, ent_coef=0.1, train_freq=32,
        gradient_steps=32, gamma=0.9999, tau=0.01, learning_starts=0, use_sde=True,
        policy_kwargs=dict(log_std_init=-3.67, net_arch=[64, 64]))),
    "LunarLanderContinuous-v3": ("PPO", 1_000_000, dict(n_envs=16, normalize=False), dict(
        n_steps=1024, batch_size=64, gae_lambda=0.98, gamma=0.999, n_epochs=4, ent_coef=0.01)),
    "Acrobot-v1": ("PPO", 500_000, dict(n_envs=16, normalize=True), dict(
        n_steps=256, gae_lambda=0.94, gamma=0.99, n_epochs=4, ent_coef=0.0)),
    "LunarLander-v3": ("PPO", 1_000_000, dict(n_envs=16, normalize=False), dict(
        n_steps=1024, batch_size=64, gae_lambda=0.98, gamma=0.999, n_epochs=4, ent_coef=0.01)),
}


class _WallClock(BaseCallback):
    """Stop training after ``seconds`` of wall time."""

    def __init__(self, seconds: float) -> None:
        super().__init__()
        self.deadline = time.perf_counter() + seconds

    def _on_step(self) -> bool:
        return time.perf_counter() < self.deadline


def train(env_id: str, minutes: float | None = None) -> None:
    algo, steps, env_kw, kw = TEACHERS[env_id]
    out = OUT / env_id
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    venv = make_vec_env(env_id, n_envs=env_kw["n_envs"], seed=0)
    if env_kw["normalize"]:
        venv = VecNormalize(venv, gamma=kw.get("gamma", 0.99))
    model = {"PPO": PPO, "SAC": SAC}[algo]("MlpPolicy", venv, seed=0, device="cpu", **kw)
    model.learn(total_timesteps=steps,
                callback=_WallClock(60 * minutes) if minutes else None)
    model.save(out / "model.zip")
    if env_kw["normalize"]:
        venv.save(str(out / "vecnormalize.pkl"))
    seconds = time.perf_counter() - start
    (out / "seconds.json").write_text(json.dumps(
        {"env": env_id, "algo": algo, "timesteps": int(model.num_timesteps),
         "timesteps_planned": steps, "seconds": round(seconds, 1),
         "gymnasium": gym.__version__}, indent=1) + "\n")
    print(env_id, algo, steps, f"{seconds:.0f}s", flush=True)


if __name__ == "__main__":
    torch.set_num_threads(1)
    args = sys.argv[1:]
    minutes = None
    if args[:1] == ["--minutes"]:
        minutes, args = float(args[1]), args[2:]
    for env_id in args or list(TEACHERS):
        train(env_id, minutes)
