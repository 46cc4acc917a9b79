"""One masked policy step's network work, packed against the full-batch loop it replaced.

`StackGRU.sample` and `StackGRU.forward(steps=)` advance only the rows still running; before,
every row went through the GRU at every step until the longest row ended. Under the grammar
mask nearly every batch of 80 holds a row cut at the length limit, so that was 80 x 101 steps
a batch. Measured on the shipped generator, masked (`--grammar-mask`), one torch thread: the
sampling of 80 molecules, and teacher forcing + backward over them and 10 more (the anchor's
share). The packed sampler must draw the same tokens (checked here and in
tests/test_chem_packed.py); teacher forcing must agree to 1e-4. Target >= 1.5x.

    .venv/bin/python benchmarks/bench_chem_packed.py [--batch 80] [--repeats 5]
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
import torch.nn.functional as F

from sreinforce.chem import weights
from sreinforce.chem.vocab import END_ID, pad_ids

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from chem_reference import full_loop_sample
from record import write


def teacher_forcing(model, ids, mask, packed):
    model.zero_grad()
    logits = model(ids, steps=mask[:, 1:].sum(1) if packed else None)
    lp = F.log_softmax(logits, -1).gather(-1, ids[:, 1:, None])[..., 0] * mask[:, 1:]
    lp.sum().backward()
    return lp.detach()


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--batch", type=int, default=80)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    torch.set_num_threads(1)
    load = os.getloadavg()
    model, _ = weights.generator(None)
    runs: dict[str, list[float]] = {k: [] for k in ("sample packed", "sample full",
                                                    "forward+backward packed",
                                                    "forward+backward full")}
    same_tokens, max_diff, cut = True, 0.0, []
    for r in range(args.repeats):  # alternated, so the load falls on both alike
        model.grammar = True
        start = time.perf_counter()
        got, mask = model.sample(args.batch, generator=torch.Generator().manual_seed(r))
        runs["sample packed"].append(time.perf_counter() - start)
        model.grammar = False  # the reference loop masks by itself
        start = time.perf_counter()
        want = full_loop_sample(model, args.batch, torch.Generator().manual_seed(r), True)
        runs["sample full"].append(time.perf_counter() - start)
        same_tokens &= bool(np.array_equal(got, want))
        cut.append(int((~np.any(got == END_ID, axis=1)).sum()))
        extra, _ = model.sample(10, generator=torch.Generator().manual_seed(1000 + r))
        seqs = [row[m] for row, m in zip(got, mask, strict=True)] + list(extra)
        ids, tmask = (torch.from_numpy(a) for a in pad_ids(seqs))
        out = {}
        for packed in (True, False):
            name = f"forward+backward {'packed' if packed else 'full'}"
            start = time.perf_counter()
            out[packed] = teacher_forcing(model, ids, tmask, packed)
            runs[name].append(time.perf_counter() - start)
        max_diff = max(max_diff, float((out[True] - out[False]).abs().max()))
    med = {k: statistics.median(v) for k, v in runs.items()}
    step = {k: med[f"sample {k}"] + med[f"forward+backward {k}"] for k in ("packed", "full")}
    ratio = step["full"] / step["packed"]
    for name, sec in med.items():
        print(f"{name:24s} {sec:.3f} s (median of {args.repeats})")
    print(f"rows cut at the length limit per batch: {cut}")
    print(f"ratio full / packed (sampling + teacher forcing + backward): {ratio:.2f}x "
          f"(target >= 1.5x); same tokens: {same_tokens}; max |log-prob diff| {max_diff:.1e}")
    write("bench_chem_packed", {"batch": args.batch, "repeats": args.repeats,
                                "seconds_median": med, "seconds_runs": runs, "ratio": ratio,
                                "target_ratio": 1.5, "same_tokens": same_tokens,
                                "max_logp_diff": max_diff, "cut_rows": cut}, load,
          f"benchmarks/bench_chem_packed.py --batch {args.batch} --repeats {args.repeats}")
    if not same_tokens or max_diff > 1e-4:
        raise SystemExit("the packed and the full passes disagree")


if __name__ == "__main__":
    main()
