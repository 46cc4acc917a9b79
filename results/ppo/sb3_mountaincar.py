"""stable-baselines3's own PPO on the zoo's MountainCarContinuous-v0 row, seeds 0-4: does the
reference implementation find the flag on every seed in 2e4 steps? (issue 13's PPO network goal)

    python results/ppo/sb3_mountaincar.py [SEEDS]   # writes results/ppo/sb3-mountaincar.json

The zoo's row (rl-baselines3-zoo hyperparams/ppo.yml): normalize true (VecNormalize, gamma
0.9999), n_envs 1, 2e4 steps, batch 256, n_steps 8, gamma 0.9999, lr 7.77e-5, ent_coef 0.00429,
clip 0.1, 10 epochs, GAE lambda 0.9, max_grad_norm 5, vf_coef 0.19, gSDE, log_std_init -3.29,
ortho_init False. Greedy evaluation as ours: 100 episodes, env seeds 10000+i, observations
normalised with the frozen training statistics.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

OUT = Path(__file__).parent / "sb3-mountaincar.json"


def run(seed: int) -> dict:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("MountainCarContinuous-v0")]),
                        gamma=0.9999)
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, n_steps=8,
                batch_size=256, gamma=0.9999, learning_rate=7.77e-5, ent_coef=0.00429,
                clip_range=0.1, n_epochs=10, gae_lambda=0.9, max_grad_norm=5, vf_coef=0.19,
                use_sde=True, policy_kwargs=dict(log_std_init=-3.29, ortho_init=False))
    t0 = time.perf_counter()
    model.learn(total_timesteps=20_000)
    wall = time.perf_counter() - t0
    env = gym.make("MountainCarContinuous-v0")
    returns = []
    for i in range(100):
        obs, _ = env.reset(seed=10000 + i)
        total, done = 0.0, False
        while not done:
            action, _ = model.predict(venv.normalize_obs(obs[None]), deterministic=True)
            obs, r, term, trunc, _ = env.step(action[0])
            total += float(r)
            done = term or trunc
        returns.append(total)
    return {"seed": seed, "greedy_mean": float(np.mean(returns)),
            "greedy_std": float(np.std(returns)), "train_seconds": wall}


def main() -> None:
    torch.set_num_threads(1)
    seeds = [int(s) for s in sys.argv[1].split(",")] if sys.argv[1:] else list(range(5))
    rows = []
    for seed in seeds:
        rows.append(run(seed))
        print(json.dumps(rows[-1]), flush=True)
    import stable_baselines3

    OUT.write_text(json.dumps({"sb3": stable_baselines3.__version__, "runs": rows,
                               "mean": float(np.mean([r["greedy_mean"] for r in rows]))},
                              indent=1) + "\n")


if __name__ == "__main__":
    main()
