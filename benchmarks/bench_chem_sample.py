"""The sampler's network steps in blocks of rows against one block of the whole batch.

`StackGRU.sample` steps the GRU and the stack over blocks of `generator.SAMPLE_BLOCK` rows
(1024); before, the whole batch went through each step at once. A row's numbers do not depend
on the rows beside it, so both draw the same tokens (checked here and in
tests/test_chem_packed.py). A 10,000-molecule evaluation (`chem train`'s before and after
rows) is where it shows: the whole batch's stack is 41 MB, written to fresh memory at every
step. Measured on the shipped generator, one torch thread, masked (`--grammar-mask`) and not,
the two alternated. Target >= 1.3x on 10,000 molecules.

    .venv/bin/python benchmarks/bench_chem_sample.py [--n 10000] [--repeats 3]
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

from sreinforce.chem import generator, weights

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import write


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=10000)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    torch.set_num_threads(1)
    load = os.getloadavg()
    model, _ = weights.generator(None)
    blocked = generator.SAMPLE_BLOCK
    runs: dict[str, list[float]] = {}
    same = True
    for r in range(args.repeats):
        for grammar in (True, False):
            model.grammar = grammar
            out = {}
            for name, block in (("blocks", blocked), ("one block", args.n)):
                generator.SAMPLE_BLOCK = block
                start = time.perf_counter()
                out[name] = model.sample(args.n, generator=torch.Generator().manual_seed(r))
                key = f"{name}, {'masked' if grammar else 'unmasked'}"
                runs.setdefault(key, []).append(time.perf_counter() - start)
            same &= all(np.array_equal(a, b) for a, b in zip(out["blocks"], out["one block"],
                                                             strict=True))
    generator.SAMPLE_BLOCK = blocked
    med = {k: statistics.median(v) for k, v in runs.items()}
    ratios = {g: med[f"one block, {g}"] / med[f"blocks, {g}"] for g in ("masked", "unmasked")}
    for name, sec in med.items():
        print(f"{name:22s} {sec:.2f} s (median of {args.repeats})")
    print(f"ratio one block / blocks of {blocked}: masked {ratios['masked']:.2f}x, unmasked "
          f"{ratios['unmasked']:.2f}x (target >= 1.3x); same tokens: {same}")
    write("bench_chem_sample", {"n": args.n, "block": blocked, "repeats": args.repeats,
                                "seconds_median": med, "seconds_runs": runs, "ratio": ratios,
                                "target_ratio": 1.3, "same_tokens": same}, load,
          f"benchmarks/bench_chem_sample.py --n {args.n} --repeats {args.repeats}")
    if not same:
        raise SystemExit("the blocked and the one-block samplers disagree")


if __name__ == "__main__":
    main()
