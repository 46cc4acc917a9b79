"""S-PPO's online Acrobot formulas on a fresh block of episodes: the greedy return of each
run's formula (policy.json, as deployed) on env seeds 20000+i, 300 episodes, beside the
100-episode `symbolic_eval_greedy` (env seeds 10000+i) the goals are counted on.

    PYTHONPATH=src python results/ppo/acrobot-seeds/fresh.py NAME=DIR[:SEEDS] ...

Each DIR is a `sreinforce experiment` directory (ppo-acrobot/s-ppo/seedN inside); SEEDS is a
comma list (default 0-9, the seeds present). Writes fresh.json beside this script (groups
already there are kept; a NAME given again is remade)."""

import json
import sys
from pathlib import Path

import numpy as np

from sreinforce.algorithms import load
from sreinforce.algorithms.select import returns

BASE, EPISODES = 20000, 300
OUT = Path(__file__).parent / "fresh.json"
groups = json.loads(OUT.read_text())["groups"] if OUT.exists() else {}
for arg in sys.argv[1:]:
    name, _, rest = arg.partition("=")
    where, _, seeds = rest.partition(":")
    chosen = [int(s) for s in seeds.split(",")] if seeds else list(range(10))
    rows = []
    for s in chosen:
        run = Path(where) / f"ppo-acrobot/s-ppo/seed{s}"
        if not (run / "summary.json").exists():
            continue
        agent = load(run)
        r = returns(agent.make_env(), agent.symbolic_policy,
                    [BASE + i for i in range(EPISODES)])
        test = json.loads((run / "summary.json").read_text())["symbolic_eval_greedy"]["mean"]
        rows.append({"seed": s, "fresh": float(r.mean()), "fresh_std": float(r.std()),
                     "stalled_500": int((r <= -500).sum()), "test_10000": test})
        agent.close()
    fresh = [r["fresh"] for r in rows]
    first5 = [r["fresh"] for r in rows if r["seed"] < 5]
    groups[name] = {"runs": rows, "fresh_mean": float(np.mean(fresh)),
                    "fresh_mean_seeds_0_4": float(np.mean(first5)) if first5 else None,
                    "test_mean": float(np.mean([r["test_10000"] for r in rows]))}
    print(f"{name:28s} seeds {len(rows):2d}  fresh {np.mean(fresh):7.2f}  "
          f"(seeds 0-4 {np.mean(first5):7.2f})  test {groups[name]['test_mean']:7.2f}")
OUT.write_text(json.dumps({"episodes": EPISODES, "env_seeds": [BASE, BASE + EPISODES - 1],
                           "groups": groups}, indent=1) + "\n")
