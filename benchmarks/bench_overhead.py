"""Wall time of S-REINFORCE relative to REINFORCE on CartPole-v0, full 2000-episode schedule,
same seed, same run: SR in the background worker vs in line, fast vs paper SR budget, and
where the time goes (rollout, update, SR time in the loop; SR CPU seconds in the engine; CPU
seconds of the training process and of the worker).

    .venv/bin/python benchmarks/bench_overhead.py [--episodes 2000] [--seed 0] [--skip-paper]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

from sreinforce.algorithms import registry

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import write


def run(algo: str, out: Path, episodes: int, seed: int, **overrides) -> dict:
    agent = registry()[algo].from_preset("cartpole", seed=seed, episodes=episodes,
                                          eval_episodes=20, **overrides)
    start, cpu = time.perf_counter(), time.process_time()
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    agent.learn(out=out, progress=False)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the SR worker, waited for at the end
    worker_cpu = (after.ru_utime + after.ru_stime) - (children.ru_utime + children.ru_stime)
    rows = list(csv.DictReader(open(out / "timing.csv")))
    summary = json.loads((out / "summary.json").read_text())
    parts = {k: sum(float(r[k]) for r in rows) for k in
             ("rollout_seconds", "update_seconds", "sr_wait_seconds")}
    steps = sum(int(r["length"]) for r in csv.DictReader(open(out / "metrics.csv")))
    return {"wall": wall, "cpu": cpu, "worker_cpu": worker_cpu, **parts, "steps": steps,
            "sr_cpu": summary.get("sr_seconds", 0.0),
            "final": summary["final_return"],
            "sym_greedy": summary.get("symbolic_eval_greedy", {}).get("mean")}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--episodes", type=int, default=2000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--skip-paper", action="store_true", help="skip the paper-budget run")
    p.add_argument("--repeats", type=int, default=3, help="median wall time of N repeats")
    args = p.parse_args()
    variants = [("REINFORCE", "reinforce", {}),
                ("S-REINFORCE fast, worker", "s-reinforce", {}),
                ("S-REINFORCE fast, in line", "s-reinforce", {"sr_sync": True})]
    if not args.skip_paper:
        variants.append(("S-REINFORCE paper, worker", "s-reinforce", {"sr_budget": "paper"}))
    load = os.getloadavg()
    results, walls = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):  # interleaved, so a busy spell hits every variant
            for i, (name, algo, kw) in enumerate(variants):
                if kw.get("sr_budget") == "paper" and r:
                    continue
                result = run(algo, Path(tmp) / f"{i}-{r}", args.episodes, args.seed, **kw)
                results.setdefault(name, []).append(result)
    for name, runs in results.items():
        walls[name] = [x["wall"] for x in runs]
        results[name] = sorted(runs, key=lambda x: x["wall"])[len(runs) // 2]
        results[name]["wall"] = statistics.median(walls[name])
    base = results["REINFORCE"]["wall"]
    base_cpu = results["REINFORCE"]["cpu"]
    print(f"{'variant':28s} {'wall s':>8s} {'ratio':>6s} {'cpu s':>6s} {'cpu ratio':>9s} "
          f"{'worker':>6s} {'rollout':>8s} {'update':>7s} {'SR wait':>8s} {'SR cpu':>7s} "
          f"{'final':>7s} {'sym greedy':>10s}")
    for name, r in results.items():
        sym = "" if r["sym_greedy"] is None else f"{r['sym_greedy']:.1f}"
        print(f"{name:28s} {r['wall']:8.1f} {r['wall'] / base:6.2f} {r['cpu']:6.1f} "
              f"{r['cpu'] / base_cpu:9.2f} {r['worker_cpu']:6.1f} {r['rollout_seconds']:8.1f} "
              f"{r['update_seconds']:7.1f} {r['sr_wait_seconds']:8.1f} {r['sr_cpu']:7.1f} "
              f"{r['final']:7.1f} {sym:>10s}")
    print("cpu: CPU seconds of the training process (the worker's apart): on a busy machine "
          "the wall ratio measures the other jobs as much as ours")
    print(f"wall: median of {args.repeats} repeats (paper budget: 1 run); "
          "target: fast, worker ratio <= 1.5")
    write("bench_overhead", {
        "episodes": args.episodes, "seed": args.seed, "repeats": args.repeats,
        "median": results, "wall_runs": walls,
        "ratio": {name: r["wall"] / base for name, r in results.items()},
        "cpu_ratio": {name: r["cpu"] / base_cpu for name, r in results.items()},
        "target_ratio": {"S-REINFORCE fast, worker": 1.5}}, load,
        f"benchmarks/bench_overhead.py --episodes {args.episodes} --repeats {args.repeats}"
        + (" --skip-paper" if args.skip_paper else ""))


if __name__ == "__main__":
    main()
