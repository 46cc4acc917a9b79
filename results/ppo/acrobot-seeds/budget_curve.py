"""PPO's Acrobot network, greedy on env seeds 10000+i (100 episodes), after each of its last
updates: what each update S-PPO gives up to the budget costs (is_data='states' leaves the
network PPO's until it stops, so an S-PPO run of N updates has PPO's network at update N).

    PYTHONPATH=src python results/ppo/acrobot-seeds/budget_curve.py --seeds 0-4 --out A.json
    python results/ppo/acrobot-seeds/budget_curve.py --merge A.json B.json   # budget_curve.json

``--merge`` writes budget_curve.json beside this script: every seed's curve and, per update N,
the network at N minus the network at the last update, paired over seeds (mean, standard error,
and whether it meets the issue's -1 SE).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path


def measure(seeds: str, first: int, out: str) -> None:
    from sreinforce.algorithms.ppo import PPO
    from sreinforce.config import from_preset

    lo, _, hi = seeds.partition("-")
    curves: dict[str, dict[str, float]] = {}
    for seed in range(int(lo), int(hi or lo) + 1):
        t0 = time.perf_counter()
        agent = PPO(config=from_preset("ppo-acrobot", algo="ppo", seed=seed))
        curve: dict[str, float] = {}

        def after(agent: PPO, row: dict, curve: dict[str, float] = curve) -> None:
            if agent.update >= first:
                curve[str(agent.update)] = agent.evaluate(100, greedy=True)["mean"]

        agent.learn(progress=False, callback=after)
        curves[str(seed)] = curve
        print(seed, round(time.perf_counter() - t0), curve, flush=True)
        Path(out).write_text(json.dumps(curves, indent=1) + "\n")


def merge(paths: list[str]) -> None:
    curves: dict[str, dict[str, float]] = {}
    for p in paths:
        curves.update(json.loads(Path(p).read_text()))
    curves = dict(sorted(curves.items(), key=lambda kv: int(kv[0])))
    last = max(int(u) for c in curves.values() for u in c)
    paired = {}
    for u in sorted({int(u) for c in curves.values() for u in c}):
        d = [c[str(u)] - c[str(last)] for c in curves.values()]
        m = sum(d) / len(d)
        se = math.sqrt(sum((x - m) ** 2 for x in d) / (len(d) - 1) / len(d)) if len(d) > 1 else 0
        paired[str(u)] = {"mean": round(m, 3), "se": round(se, 3), "met": m >= -se,
                          "network_mean": round(sum(c[str(u)] for c in curves.values())
                                                / len(d), 3)}
        print(f"update {u}: network {paired[str(u)]['network_mean']:7.2f}  minus update "
              f"{last}: {m:+.2f} +- {se:.2f}{'' if m >= -se else '  (misses -1 SE)'}")
    out = {"seeds": [int(s) for s in curves], "last_update": last, "curves": curves,
           "paired_vs_last": paired}
    (Path(__file__).parent / "budget_curve.json").write_text(json.dumps(out, indent=1) + "\n")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seeds", default="0-9")
    p.add_argument("--first", type=int, default=236, help="first update evaluated")
    p.add_argument("--out")
    p.add_argument("--merge", nargs="+", metavar="JSON")
    a = p.parse_args()
    if a.merge:
        merge(a.merge)
    elif a.out:
        measure(a.seeds, a.first, a.out)
    else:
        p.error("give --out (measure) or --merge (summarise)")


if __name__ == "__main__":
    main()
