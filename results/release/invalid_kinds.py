"""What makes a generator's strings invalid, on 10,000 samples (torch seed 1, as
eval_generator.py): syntax (a ring bond left open, unbalanced branches, other) or chemistry
(RDKit parses the string but sanitisation fails: valence, kekulisation).

    PYTHONPATH=src python results/release/invalid_kinds.py shipped|PATH/generator.pt [--grammar]

``--grammar``: sampled under the grammar mask (chem/grammar.py, `allowed_next`); a string the
mask kept from ending before ``max_length`` counts as "cut at max_length".
"""

import collections
import json
import re
import sys

import torch
from rdkit import Chem, RDLogger

from sreinforce.chem import weights
from sreinforce.chem.train import finished_smiles

RING = re.compile(r"%\d\d|\d")


def kind(smiles: str) -> str:
    if not smiles:
        return "cut at max_length"
    if Chem.MolFromSmiles(smiles) is not None:
        return "valid"
    mol = Chem.MolFromSmiles(smiles, sanitize=False)
    if mol is not None:
        try:
            Chem.SanitizeMol(mol)
        except Exception as exc:  # noqa: BLE001 - RDKit raises its own types
            return "chemistry: " + type(exc).__name__
        return "chemistry: other"
    depth, negative = 0, False
    for ch in smiles:
        depth += (ch == "(") - (ch == ")")
        negative |= depth < 0
    if negative or depth:
        return "syntax: unbalanced branch"
    bare = re.sub(r"\[[^\]]*\]", "", smiles)  # ring labels outside bracket atoms
    counts = collections.Counter(RING.findall(bare))
    if any(c % 2 for c in counts.values()):
        return "syntax: ring bond left open"
    return "syntax: other"


if __name__ == "__main__":
    RDLogger.DisableLog("rdApp.*")
    torch.set_num_threads(1)
    model, meta = weights.generator(None if sys.argv[1] == "shipped" else sys.argv[1])
    grammar = "--grammar" in sys.argv[2:]
    seqs, mask = model.sample(10000, torch.Generator().manual_seed(1), grammar=grammar)
    smiles = [finished_smiles(row[m]) for row, m in zip(seqs, mask, strict=True)]
    kinds = collections.Counter(kind(s) for s in smiles)
    print(json.dumps({"gen": sys.argv[1], "grammar": grammar, "n": len(smiles),
                      **{k: round(v / len(smiles), 4) for k, v in sorted(kinds.items())}}))
