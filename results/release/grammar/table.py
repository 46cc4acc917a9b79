"""The syntax-loss probes' table (results/release/probes.md, "Training with the grammar mask"):

    python results/release/grammar/table.py

Each row is a run directory's summary.json (10,000 molecules after fine-tuning); the first rows
are the earlier probes it is compared with.
"""
import json
from pathlib import Path

HERE = Path(__file__).parent
KEYS = ("validity", "in_range_rdkit", "unique_10k", "novelty", "intdiv", "scaffold_share",
        "heavy_atoms_mean", "fcd")
RUNS = [("seeds/recipe-release-0", "the recipe (KL 0.6)"),
        ("anchor/rel0-k0-a2", "recipe, `--kl-coef 0 --anchor-coef 2`"),
        ("grammar/rel0-g1", "recipe + `--grammar-coef 1`"),
        ("grammar/rel0-k0-a2-g1", "recipe, `--kl-coef 0 --anchor-coef 2 --grammar-coef 1`")]

if __name__ == "__main__":
    pct = {"validity", "in_range_rdkit", "unique_10k", "novelty", "scaffold_share"}
    print("| run | " + " | ".join(KEYS) + " | in range of the valid | fine-tuning s |")
    print("|---" * (len(KEYS) + 3) + "|")
    for path, name in RUNS:
        f = HERE.parent / path / "summary.json"
        if not f.exists():
            continue
        s = json.loads(f.read_text())
        a = s["after"]
        cells = [f"{100 * a[k]:.1f}%" if k in pct else f"{a[k]:.3f}" for k in KEYS]
        share = a["in_range_rdkit"] / a["validity"] if a["validity"] else float("nan")
        print(f"| {name} | " + " | ".join(cells)
              + f" | {100 * share:.1f}% | {s['finetune_seconds']:.0f} |")
