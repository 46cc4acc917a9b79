"""Our PPO against stable-baselines3's PPO: same hyperparameters, env construction and steps.

CartPole-v1 1e5 steps and LunarLanderContinuous-v3 2e5 steps with the zoo's rows (our presets
ppo-cartpole and ppo-lunarlander), ``render_mode=None`` for both (SB3's ``make_vec_env`` would
pass ``rgb_array``, which slows LunarLander 3x), torch 1 thread, runs interleaved (ours, SB3)
per seed so machine load hits both alike. Reports per env the median over seeds of the wall
time, the non-env time (wall minus time inside the vector env's step/reset), both final returns
(mean of the last 50 training episodes), and where our time goes. Writes
``benchmarks/results/bench_ppo.json``. Needs the ``sb3`` extra.

    python benchmarks/bench_ppo.py [--seeds 3] [--envs cartpole,lunarlander] [--s-ppo]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from sreinforce.config import PRESETS

OUT = Path(__file__).parent / "results" / "bench_ppo.json"
CASES = {"cartpole": ("ppo-cartpole", 100_000), "lunarlander": ("ppo-lunarlander", 200_000)}


def ours(preset: str, steps: int, seed: int, algo: str = "ppo") -> dict:
    from sreinforce.algorithms import registry

    # S-PPO's overhead is its loop's: the one-off tuning of the final formula's constants
    # (the presets' sr_tune_evaluations, seconds in summary.json's sr_tune) is left out, and so
    # are ppo-cartpole's selection episodes (sr_select_episodes 3: about 20 s of greedy formula
    # episodes per 1e5-step run, results/ppo/README.md)
    extra = {"sr_tune_evaluations": 0, "sr_select_episodes": 0} if algo == "s-ppo" else {}
    agent = registry()[algo].from_preset(preset, seed=seed, total_steps=steps, **extra)
    t0 = time.perf_counter()
    agent.learn(progress=False)
    wall = time.perf_counter() - t0
    agent.close()
    split = agent.time_split
    return {"wall_seconds": wall, "non_env_seconds": wall - split["env"],
            "final_return": float(np.mean(agent.returns[-50:])), "steps": agent.steps,
            "time_split_seconds": dict(split)}


def sb3(preset: str, steps: int, seed: int) -> dict:
    from stable_baselines3 import PPO as SB3PPO
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper

    p = PRESETS[preset]

    class Timed(VecEnvWrapper):
        env_seconds = 0.0

        def reset(self):
            t = time.perf_counter()
            out = self.venv.reset()
            Timed.env_seconds += time.perf_counter() - t
            return out

        def step_wait(self):
            t = time.perf_counter()
            out = self.venv.step_wait()
            Timed.env_seconds += time.perf_counter() - t
            return out

    Timed.env_seconds = 0.0
    venv = Timed(DummyVecEnv([lambda: Monitor(gym.make(p["env"], render_mode=None))
                              for _ in range(p["n_envs"])]))

    def lin(v):  # the zoo's lin_<v>: v times SB3's progress_remaining
        return lambda progress: progress * v

    model = SB3PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0,
                   n_steps=p["n_steps"], batch_size=p.get("batch_size", 64),
                   n_epochs=p["n_epochs"], gamma=p["gamma"], gae_lambda=p["gae_lambda"],
                   ent_coef=p.get("ent_coef", 0.0),
                   learning_rate=lin(p["lr"]) if p.get("anneal_lr") else p.get("lr", 3e-4),
                   clip_range=lin(p["clip_range"]) if p.get("anneal_clip")
                   else p.get("clip_range", 0.2))
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    returns = [e["r"] for e in model.ep_info_buffer][-50:]
    return {"wall_seconds": wall, "non_env_seconds": wall - Timed.env_seconds,
            "final_return": float(np.mean(returns)), "steps": int(model.num_timesteps)}


def median(runs: list[dict], key: str) -> float:
    return float(statistics.median(r[key] for r in runs))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--envs", default="cartpole,lunarlander")
    ap.add_argument("--s-ppo", action="store_true", help="also time S-PPO (its overhead)")
    ap.add_argument("--steps", type=int, default=None,
                    help="override the env steps of every case (a shorter run on a busy machine)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    report = {"machine": {"nproc": os.cpu_count(), "platform": platform.platform(),
                          "load_average_at_end": [round(x, 2) for x in os.getloadavg()]},
              "torch_threads": 1, "envs": {}}
    if OUT.exists():  # keep the other envs' entries of an earlier call
        report["envs"] = json.loads(OUT.read_text()).get("envs", {})
    for name in args.envs.split(","):
        preset, steps = CASES[name]
        steps = args.steps or steps
        runs: dict[str, list[dict]] = {"ours": [], "sb3": []}
        if args.s_ppo:
            runs["ours_s_ppo"] = []
        for seed in range(args.seeds):
            runs["ours"].append(ours(preset, steps, seed))
            runs["sb3"].append(sb3(preset, steps, seed))
            if args.s_ppo:
                runs["ours_s_ppo"].append(ours(preset, steps, seed, algo="s-ppo"))
            print(name, seed, {k: round(v[-1]["wall_seconds"], 1) for k, v in runs.items()},
                  {k: round(v[-1]["final_return"], 1) for k, v in runs.items()}, flush=True)
        entry = {"preset": preset, "steps": steps, "seeds": args.seeds, "runs": runs,
                 "command": f"python benchmarks/bench_ppo.py --seeds {args.seeds} --envs {name}"
                            + (" --s-ppo" if args.s_ppo else "")
                            + (f" --steps {args.steps}" if args.steps else "")}
        for who in runs:
            entry[who] = {k: median(runs[who], k) for k in ("wall_seconds", "non_env_seconds",
                                                            "final_return")}
            entry[who]["final_return_per_seed"] = [r["final_return"] for r in runs[who]]
        entry["wall_ratio_sb3_over_ours"] = entry["sb3"]["wall_seconds"] / \
            entry["ours"]["wall_seconds"]
        entry["non_env_ratio_sb3_over_ours"] = entry["sb3"]["non_env_seconds"] / \
            entry["ours"]["non_env_seconds"]
        entry["ours_time_split_median_seconds"] = {
            k: float(statistics.median(r["time_split_seconds"][k] for r in runs["ours"]))
            for k in runs["ours"][0]["time_split_seconds"]}
        if args.s_ppo:
            entry["s_ppo_overhead"] = entry["ours_s_ppo"]["wall_seconds"] / \
                entry["ours"]["wall_seconds"]
        report["envs"][name] = entry
        OUT.parent.mkdir(parents=True, exist_ok=True)
        OUT.write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps({k: {kk: vv for kk, vv in v.items() if kk != "runs"}
                      for k, v in report["envs"].items()}, indent=2))


if __name__ == "__main__":
    main()
