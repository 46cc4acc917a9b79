"""Are warm-started ('fast') formulas as good as paper-budget ones? Compares two experiment
directories of the same preset and seeds: median held-out R2 over all fits (sr_fits.csv) and
the greedy standalone return of the final formula (summary.json), per seed and overall.

    .venv/bin/python benchmarks/compare_sr_budget.py runs/paper runs/cartpole-paper-budget \
        [--preset cartpole]

Criterion (issue 4): fast may be the default if its median held-out R2 is at most 0.02 below
and its greedy standalone return at most 5% below the paper budget's.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
from pathlib import Path


def collect(root: Path, preset: str) -> dict[str, dict[str, float]]:
    out = {}
    for run in sorted((root / preset / "s-reinforce").glob("seed*")):
        summary = json.loads((run / "summary.json").read_text())
        r2 = [float(r["r2_heldout"]) for r in csv.DictReader(open(run / "sr_fits.csv"))
              if r["r2_heldout"] not in ("", "-inf")]
        out[run.name] = {"r2_heldout": statistics.median(r2),
                         "greedy": summary["symbolic_eval_greedy"]["mean"],
                         "sampling": summary["symbolic_eval"]["mean"],
                         "sr_seconds": summary["sr_seconds"],
                         "wall_seconds": summary["wall_seconds"]}
    return out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("fast", type=Path)
    p.add_argument("paper", type=Path)
    p.add_argument("--preset", default="cartpole")
    args = p.parse_args()
    fast, paper = collect(args.fast, args.preset), collect(args.paper, args.preset)
    seeds = sorted(set(fast) & set(paper))
    print(f"{'seed':6s} {'R2 fast':>8s} {'R2 paper':>9s} {'greedy fast':>12s} "
          f"{'greedy paper':>13s} {'SR s fast':>10s} {'SR s paper':>11s}")
    for s in seeds:
        f, q = fast[s], paper[s]
        print(f"{s:6s} {f['r2_heldout']:8.4f} {q['r2_heldout']:9.4f} {f['greedy']:12.1f} "
              f"{q['greedy']:13.1f} {f['sr_seconds']:10.1f} {q['sr_seconds']:11.1f}")
    med = {k: {name: statistics.median(d[s][name] for s in seeds) for name in
               ("r2_heldout", "greedy", "sr_seconds")} for k, d in (("fast", fast),
                                                                     ("paper", paper))}
    r2_gap = med["paper"]["r2_heldout"] - med["fast"]["r2_heldout"]
    greedy_ratio = med["fast"]["greedy"] / med["paper"]["greedy"]
    print(f"median held-out R2: fast {med['fast']['r2_heldout']:.4f}, paper "
          f"{med['paper']['r2_heldout']:.4f} (gap {r2_gap:+.4f}, limit 0.02)")
    print(f"median greedy return: fast {med['fast']['greedy']:.1f}, paper "
          f"{med['paper']['greedy']:.1f} (ratio {greedy_ratio:.3f}, limit 0.95)")
    print(f"median SR CPU seconds: fast {med['fast']['sr_seconds']:.1f}, paper "
          f"{med['paper']['sr_seconds']:.1f} "
          f"({med['paper']['sr_seconds'] / med['fast']['sr_seconds']:.1f}x)")
    verdict = r2_gap <= 0.02 and greedy_ratio >= 0.95
    print("fast budget qualifies as the default" if verdict else "fast budget does NOT qualify")


if __name__ == "__main__":
    main()
