"""The probe tables of results/release/probes.md, from the committed run directories:

    python results/release/probe_table.py anchor     # "A forward-KL anchor"
    python results/release/probe_table.py grammar    # "Training with the grammar mask"
    python results/release/probe_table.py mask       # "The masked policy"
    python results/release/probe_table.py packed     # "Packed passes and masked targets"

Each row is a run directory's summary.json (10,000 molecules after fine-tuning); the in-range
share is of the valid molecules (chem/evaluate.py).
"""
import json
import sys
from pathlib import Path

HERE = Path(__file__).parent
KEYS = ("validity", "in_range_rdkit", "unique_10k", "novelty", "intdiv", "scaffold_share",
        "heavy_atoms_mean", "fcd")
PCT = {"validity", "in_range_rdkit", "unique_10k", "novelty", "scaffold_share"}
RECIPE = ("seeds/recipe-release-0", "the recipe (KL 0.6)")
K0A2 = ("anchor/rel0-k0-a2", "recipe, `--kl-coef 0 --anchor-coef 2`")
TABLES = {
    "anchor": [RECIPE,
               ("anchor/rel0-a2", "recipe + `--anchor-coef 2`"),
               ("anchor/rel0-a5", "recipe + `--anchor-coef 5`"),
               K0A2,
               ("anchor/rel0-k0-a5", "recipe, `--kl-coef 0 --anchor-coef 5`"),
               ("anchor/rel0-pure-a1", "anchor alone (no policy gradient, no KL), coef 1")],
    "grammar": [RECIPE, K0A2,
                ("grammar/rel0-g1", "recipe + `--grammar-coef 1`"),
                ("grammar/rel0-k0-a2-g1",
                 "recipe, `--kl-coef 0 --anchor-coef 2 --grammar-coef 1`"),
                ("grammar/rel0-mask", "recipe, every draw masked (probe patch)"),
                ("grammar/rel0-k0-a2-mask",
                 "recipe, `--kl-coef 0 --anchor-coef 2`, every draw masked (probe patch)")],
    "mask": [RECIPE, K0A2,
             ("grammar/rel0-gm", "recipe + `--grammar-mask`"),
             ("grammar/rel0-gm-sim25", "recipe + mask + `--similarity-bucket 25`"),
             ("grammar/rel0-gm-a05", "recipe + mask + `--anchor-coef 0.5`"),
             ("grammar/rel0-gm-sim25-a05", "recipe + mask + sim 25 + anchor 0.5"),
             ("grammar/rel0-gm-sim25-a1", "recipe + mask + sim 25 + anchor 1"),
             ("grammar/rel0-k0-a2-gm", "recipe, `--kl-coef 0 --anchor-coef 2` + mask"),
             ("grammar/rel0-gm-a1-it100", "recipe + mask + anchor 1, `--n-iterations 100`"),
             ("grammar/rel0-gm-a1-b20", "recipe + mask + anchor 1, `--n-policy-replay 20`"),
             ("grammar/rel0-gm-a1-b20-lr3", "recipe + mask + anchor 1, replay 20, `--lr 3e-3`"),
             ("grammar/rel0-gm-a1-b40", "recipe + mask + anchor 1, `--n-policy-replay 40`"),
             ("grammar/rel0-gm-a1-b40-ro0", "recipe + mask + anchor 1, replay 40, `--reward-out 0`"),
             ("grammar/rel0-gm-a05-b40", "recipe + mask + anchor 0.5, replay 40"),
             ("grammar/rel0-gm-a05-b80", "recipe + mask + anchor 0.5, replay 80")],
    "packed": [("grammar/rel0-gm-a05-b80", "ReLeaSE, the masked recipe, before packing"),
               ("grammar/rel0-gm-a05-b80-packed", "ReLeaSE, the masked recipe, packed passes"),
               ("grammar/rel0-gm-a05-b120-p10",
                "ReLeaSE, packed, `--n-policy-replay 120 --n-policy 10`"),
               ("grammar/srel0-gm-a05-b80", "S-ReLeaSE, before packing, unmasked targets"),
               ("grammar/srel0-gm-a05-b80-masked-targets",
                "S-ReLeaSE, packed, masked targets")],
}

if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1] not in TABLES:
        sys.exit(f"usage: python {sys.argv[0]} {'|'.join(TABLES)}")
    print("| run | " + " | ".join(KEYS) + " | anchor molecules |")
    print("|---" * (len(KEYS) + 2) + "|")
    for path, name in TABLES[sys.argv[1]]:
        s = json.loads((HERE / path / "summary.json").read_text())
        a = s["after"]
        cells = [f"{100 * a[k]:.1f}%" if k in PCT else f"{a[k]:.3f}" for k in KEYS]
        print(f"| {name} | " + " | ".join(cells) + f" | {s.get('anchor_molecules', '-')} |")
