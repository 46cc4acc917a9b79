"""Fuzz: >= 10^5 (random formula, input) cases must evaluate finite on the documented range
(|x| <= 100, formulas up to 12 leaves, every primitive) and give valid distributions; then
10^4 formula strings (parsed or refused, nothing executed) and 10^4 policy.json documents
(loaded or refused, exported and imported, nothing executed), each printing its failures.

    .venv/bin/python benchmarks/bench_fuzz.py [--formulas 2000] [--rows 50]
        [--strings 10000] [--documents 10000]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from hypothesis import given, settings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from fuzzing import (
    OUTCOMES,
    SENTINEL_CALLS,
    check_formula,
    check_policy_doc,
    formula_texts,
    install_sentinel,
    policy_docs,
)
from strategies import INPUT_BOUND, N_FEATURES, trees

from sreinforce.policies.symbolic import SymbolicPolicy
from sreinforce.symbolic.expression import Expression


def run_checker(strategy, checker, n: int) -> list[str]:
    """``n`` hypothesis cases through ``checker``; every failure is collected, none raised."""
    failures: list[str] = []

    @settings(max_examples=n, deadline=None, database=None)
    @given(strategy)
    def fuzz(case):
        result = checker(case)
        if result is not None:
            failures.append(result)

    start = time.perf_counter()
    fuzz()
    print(f"  ({time.perf_counter() - start:.1f} s)")
    return failures


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--formulas", type=int, default=2000)
    p.add_argument("--rows", type=int, default=50)
    p.add_argument("--strings", type=int, default=10_000)
    p.add_argument("--documents", type=int, default=10_000)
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
    install_sentinel()
    for label, strategy, checker, n in (("formula strings", formula_texts, check_formula,
                                         args.strings),
                                        ("policy.json documents", policy_docs(),
                                         check_policy_doc, args.documents)):
        failures = run_checker(strategy, checker, n)
        print(f"{label}: {n} cases, {len(failures)} failures, {len(SENTINEL_CALLS)} code "
              f"executions so far")
        for line in sorted(set(failures))[:20]:
            print(f"  {line}")
    print("outcomes: " + ", ".join(f"{k} {v}" for k, v in sorted(OUTCOMES.items())))


if __name__ == "__main__":
    main()
