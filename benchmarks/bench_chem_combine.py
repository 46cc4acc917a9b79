"""The final combine's scoring through a `FormulaCache` against scoring each set alone.

`final._combine` scores ~500 formula sets, each the kept candidate with one token's formula
from another candidate, on the same 300 draws (rng ``[seed, 21]``). Here: ``--fits``
candidates fitted as `final_fits` fits them (``--generations`` GP generations, on the states
of 10 valid molecules of the generator, the shipped one unless ``--generator`` names a
fine-tuned ``generator_finetuned.pt``), then the first ``--trials`` combine trials, scored
without a cache and through one fresh cache, alternated ``--repeats`` times. The scores must
be equal. One torch thread.

    .venv/bin/python benchmarks/bench_chem_combine.py [--generator PT] [--trials 20]
        [--repeats 3] [--fits 3] [--generations 20]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

from sreinforce.chem import weights
from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.final import FINAL_VAL_N, _fit, _score
from sreinforce.chem.molecules import is_valid
from sreinforce.chem.symbolic_policy import FormulaCache, SymbolicTokenPolicy
from sreinforce.chem.train import finished_smiles, nn_sample, sr_data

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import write


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--generator", default=None)
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--fits", type=int, default=3)
    p.add_argument("--generations", type=int, default=20)
    args = p.parse_args()
    torch.set_num_threads(1)
    load = os.getloadavg()
    model, _ = weights.generator(args.generator)
    model.grammar = True
    config = ReleaseConfig(algo="s-release", grammar_mask=True,
                           sr_generations=args.generations)
    gen = torch.Generator().manual_seed(17)
    valid: list[np.ndarray] = []
    while len(valid) < 10:
        seqs, _ = nn_sample(model, 50, gen)
        valid += [s for s in seqs if is_valid(finished_smiles(s))]
    X, Y, _ = sr_data(model, valid[:10], np.ones(10), config)
    start = time.perf_counter()
    candidates = [_fit(X, Y, config, c, 0) for c in range(args.fits)]
    fit_seconds = time.perf_counter() - start
    kept = candidates[0]
    trials = [SymbolicTokenPolicy(kept.formulas[:k] + [other.formulas[k]] + kept.formulas[k + 1:],
                                  kept.design, kept.bounds, grammar=True)
              for k in range(len(kept.formulas)) for other in candidates[1:]
              if other.formulas[k] is not kept.formulas[k]][:args.trials]
    max_length = model.config.max_length

    def score_all(cache: FormulaCache | None) -> list[float]:
        return [_score(t, FINAL_VAL_N, max_length, np.random.default_rng([0, 21]), cache)[0]
                for t in trials]

    runs: dict[str, list[float]] = {"plain": [], "cache": []}
    scores: dict[str, list[float]] = {}
    for _ in range(args.repeats):
        for name in ("plain", "cache"):
            start = time.perf_counter()
            scores[name] = score_all(FormulaCache() if name == "cache" else None)
            runs[name].append(time.perf_counter() - start)
    same = scores["plain"] == scores["cache"]
    med = {k: statistics.median(v) for k, v in runs.items()}
    ratio = med["plain"] / med["cache"]
    print(f"{len(trials)} trials of {FINAL_VAL_N} draws; candidates fitted in {fit_seconds:.0f} s")
    for name, sec in med.items():
        print(f"{name:6s} {sec:.2f} s ({sec / len(trials):.3f} s a trial, median of "
              f"{args.repeats})")
    print(f"ratio plain / cache: {ratio:.2f}x; same scores: {same}; mean score "
          f"{np.mean(scores['plain']):.3f}")
    command = ("benchmarks/bench_chem_combine.py"
               + (f" --generator {args.generator}" if args.generator else "")
               + f" --trials {args.trials} --repeats {args.repeats} --fits {args.fits}"
               f" --generations {args.generations}")
    write("bench_chem_combine" + ("" if args.generator is None else "_finetuned"),
          {"trials": len(trials), "repeats": args.repeats, "fits": args.fits,
           "generations": args.generations, "generator": args.generator or "shipped",
           "seconds_median": med, "seconds_runs": runs, "ratio": ratio, "same_scores": same,
           "scores_mean": float(np.mean(scores["plain"]))}, load, command)
    if not same:
        raise SystemExit("the cached and the plain scores disagree")


if __name__ == "__main__":
    main()
