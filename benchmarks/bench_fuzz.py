"""Fuzz: >= 10^5 (random formula, input) cases must evaluate finite on the documented range
(|x| <= 100, formulas up to 12 leaves, every primitive) and give valid distributions.

    .venv/bin/python benchmarks/bench_fuzz.py [--formulas 2000] [--rows 50]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from hypothesis import given, settings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from strategies import INPUT_BOUND, N_FEATURES, trees

from sreinforce.policies.symbolic import SymbolicPolicy
from sreinforce.symbolic.expression import Expression


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--formulas", type=int, default=2000)
    p.add_argument("--rows", type=int, default=50)
    args = p.parse_args()
    names = [f"s{i}" for i in range(N_FEATURES)]
    count = {"cases": 0}
    rng = np.random.default_rng(0)

    @settings(max_examples=args.formulas, deadline=None, database=None)
    @given(trees)
    def check(tree):
        e = Expression(tree, names)
        x = rng.uniform(-INPUT_BOUND, INPUT_BOUND, size=(args.rows, N_FEATURES))
        v = e.evaluate(x)
        assert np.isfinite(v).all(), str(e)
        pol = SymbolicPolicy({"pi(a0)": e}, True, 2)
        probs = pol.probs(x)
        assert np.isfinite(probs).all() and np.allclose(probs.sum(1), 1.0)
        count["cases"] += args.rows

    start = time.perf_counter()
    check()
    print(f"{count['cases']} (formula, input) cases finite and valid in "
          f"{time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
