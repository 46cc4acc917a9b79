"""Per-seed table of two sets of recipe runs and their paired difference:

    python results/release/similarity/compare.py OLD_DIR NEW_DIR

Each directory holds recipe-{release,s-release}-{0,1,2}/summary.json.
"""

import json
import sys
from pathlib import Path

import numpy as np

KEYS = (("validity", 100, "%.1f"), ("in_range_rdkit", 100, "%.1f"), ("unique_10k", 100, "%.1f"),
        ("novelty", 100, "%.1f"), ("intdiv", 1, "%.3f"), ("scaffold_share", 100, "%.1f"),
        ("heavy_atoms_mean", 1, "%.1f"), ("sa_mean", 1, "%.2f"), ("qed_mean", 1, "%.2f"),
        ("fcd", 1, "%.1f"))


def after(d: Path, algo: str, seed: int) -> dict:
    s = json.loads((d / f"recipe-{algo}-{seed}" / "summary.json").read_text())
    a = dict(s["after"])
    a["formulas"] = s.get("final_formula_only", {}).get("validity")
    return a


if __name__ == "__main__":
    old, new = Path(sys.argv[1]), Path(sys.argv[2])
    print("| run | " + " | ".join(k for k, _, _ in KEYS) + " | final formulas alone |")
    print("|---|" + "---|" * (len(KEYS) + 1))
    diffs = {k: [] for k, _, _ in KEYS}
    for algo in ("release", "s-release"):
        for seed in (0, 1, 2):
            a, b = after(old, algo, seed), after(new, algo, seed)
            for label, r in (("before", a), ("with the memory", b)):
                fo = "-" if r["formulas"] is None else "%.1f" % (100 * r["formulas"])
                print(f"| {algo} {seed}, {label} | "
                      + " | ".join(fmt % (scale * r[k]) for k, scale, fmt in KEYS) + f" | {fo} |")
            for k, _, _ in KEYS:
                diffs[k].append(b[k] - a[k])
    print("| mean paired difference | " + " | ".join(
        ("%+.1f" if scale == 100 else "%+.3f") % (scale * np.mean(diffs[k]))
        for k, scale, _ in KEYS) + " | |")
