"""The anchor probes' table (results/release/probes.md, "A forward-KL anchor"):

    python results/release/anchor/table.py
"""
import json
from pathlib import Path

HERE = Path(__file__).parent
KEYS = ("validity", "in_range_rdkit", "unique_10k", "novelty", "intdiv", "scaffold_share",
        "heavy_atoms_mean", "fcd")
RUNS = [("seeds/recipe-release-0", "the recipe (KL 0.6)"),
        ("anchor/rel0-a2", "recipe + `--anchor-coef 2`"),
        ("anchor/rel0-a5", "recipe + `--anchor-coef 5`"),
        ("anchor/rel0-k0-a2", "recipe, `--kl-coef 0 --anchor-coef 2`"),
        ("anchor/rel0-k0-a5", "recipe, `--kl-coef 0 --anchor-coef 5`"),
        ("anchor/rel0-pure-a1", "anchor alone (no policy gradient, no KL), coef 1")]

if __name__ == "__main__":
    pct = {"validity", "in_range_rdkit", "unique_10k", "novelty", "scaffold_share"}
    print("| run | " + " | ".join(KEYS) + " | anchor molecules |")
    print("|---" * (len(KEYS) + 2) + "|")
    for path, name in RUNS:
        s = json.loads((HERE.parent / path / "summary.json").read_text())
        a = s["after"]
        cells = [f"{100 * a[k]:.1f}%" if k in pct else f"{a[k]:.3f}" for k in KEYS]
        print(f"| {name} | " + " | ".join(cells) + f" | {s.get('anchor_molecules', '-')} |")
