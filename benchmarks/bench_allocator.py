"""The molecule fine-tuning on glibc's malloc against tcmalloc preloaded (`LD_PRELOAD`).

`results/release/masked-b100/run.sh` preloads tcmalloc where it is installed (Debian:
`libtcmalloc-minimal4`). The allocator changes where tensors live, not what is computed:
each child process here prints a sha256 of its final weights, and the benchmark fails if
the two allocators disagree. A child runs ``--iterations`` iterations of the masked recipe's
fine-tuning (ReLeaSE, seed 0, 100 molecules a step, no evaluations). ``--concurrent`` children
run at once, two by default, as the grid runs them. The allocators alternate, and the
benchmark takes the median of ``--repeats`` x ``--concurrent`` times. Target: glibc / tcmalloc
>= 1.05x.

    .venv/bin/python benchmarks/bench_allocator.py [--iterations 3] [--repeats 3]
        [--concurrent 2] [--lib /usr/lib/x86_64-linux-gnu/libtcmalloc_minimal.so.4]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import write

TCMALLOC = "/usr/lib/x86_64-linux-gnu/libtcmalloc_minimal.so.4"


def child(iterations: int) -> None:
    import torch

    from sreinforce.chem import weights
    from sreinforce.chem.config import ReleaseConfig
    from sreinforce.chem.reward import logp_reward
    from sreinforce.chem.train import finetune

    torch.set_num_threads(1)
    config = ReleaseConfig(algo="release", seed=0, n_iterations=iterations, baseline="mean",
                           max_tries=1, gamma=1.0, kl_coef=0.6, repeat_limit=2, lr=2e-3,
                           anneal_lr=True, grammar_mask=True, anchor_coef=0.5,
                           n_policy_replay=100, reward_out=0.0)
    model, _ = weights.generator(None)
    predictor, _ = weights.predictor(config.predictor)
    start = time.perf_counter()
    finetune(model, logp_reward(predictor.predict, config), config, log=lambda s: None)
    seconds = time.perf_counter() - start
    digest = hashlib.sha256()
    for p in model.parameters():
        digest.update(p.detach().numpy().tobytes())
    print(json.dumps({"seconds": seconds, "weights": digest.hexdigest()}))


def batch(n: int, iterations: int, preload: str | None) -> list[dict]:
    env = dict(os.environ)
    env.pop("LD_PRELOAD", None)
    if preload:
        env["LD_PRELOAD"] = preload
    cmd = [sys.executable, __file__, "--child", "--iterations", str(iterations)]
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True)
             for _ in range(n)]
    out = []
    for proc in procs:
        stdout, _ = proc.communicate()
        if proc.returncode != 0:
            raise SystemExit(f"a child process failed (exit {proc.returncode})")
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--iterations", type=int, default=3)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--concurrent", type=int, default=2)
    p.add_argument("--lib", default=TCMALLOC)
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        child(args.iterations)
        return
    if not Path(args.lib).exists():
        print(f"error: {args.lib} not found: apt-get install libtcmalloc-minimal4, or pass "
              f"--lib PATH", file=sys.stderr)
        raise SystemExit(2)
    load = os.getloadavg()
    runs: dict[str, list[float]] = {"glibc": [], "tcmalloc": []}
    hashes = set()
    for _ in range(args.repeats):
        for name, preload in (("glibc", None), ("tcmalloc", args.lib)):
            for r in batch(args.concurrent, args.iterations, preload):
                runs[name].append(r["seconds"])
                hashes.add(r["weights"])
    med = {k: statistics.median(v) for k, v in runs.items()}
    ratio = med["glibc"] / med["tcmalloc"]
    same = len(hashes) == 1
    for name, sec in med.items():
        print(f"{name:9s} {sec:.2f} s for {args.iterations} iterations (median of "
              f"{len(runs[name])}, {args.concurrent} at a time)")
    print(f"ratio glibc / tcmalloc: {ratio:.3f}x (target >= 1.05x); same weights: {same}")
    write("bench_allocator", {"iterations": args.iterations, "repeats": args.repeats,
                              "concurrent": args.concurrent, "lib": args.lib,
                              "seconds_median": med, "seconds_runs": runs, "ratio": ratio,
                              "target_ratio": 1.05, "same_weights": same}, load,
          f"benchmarks/bench_allocator.py --iterations {args.iterations} --repeats "
          f"{args.repeats} --concurrent {args.concurrent}")
    if not same:
        raise SystemExit("the allocators gave different weights")


if __name__ == "__main__":
    main()
