"""Metrics of a prior conditioned on (valid and 1 < RDKit logP < 4): the mass-covering ceiling.

    PYTHONPATH=src python results/release/anchor/ceiling.py shipped|PATH/generator.pt

The first 10,000 such molecules of 5,000-sample batches (torch seed 1). The randomised-SMILES
generator: git show 3500854:src/sreinforce/chem/data/generator.pt > G.pt
"""

import json
import sys
import time

import torch
from rdkit.Chem import Crippen

from sreinforce.chem import weights
from sreinforce.chem._rdkit import Chem
from sreinforce.chem.evaluate import corpus_stats
from sreinforce.chem.metrics import benchmark, valid_canonical
from sreinforce.chem.train import finished_smiles
from sreinforce.chem.vocab import load_corpus

KEYS = ("validity", "unique_1k", "unique_10k", "novelty", "intdiv", "scaffold_share",
        "sa_mean", "qed_mean")

if __name__ == "__main__":
    torch.set_num_threads(1)
    path = None if sys.argv[1] == "shipped" else sys.argv[1]
    model, meta = weights.generator(path)
    corpus_canon, _ = corpus_stats(tuple(load_corpus()))
    t, keep, drawn = time.time(), [], 0
    g = torch.Generator().manual_seed(1)
    while len(keep) < 10000:
        seqs, mask = model.sample(5000, g)
        drawn += 5000
        for row, m in zip(seqs, mask, strict=True):
            s = finished_smiles(row[m])
            v = valid_canonical([s])
            if v and 1 < Crippen.MolLogP(Chem.MolFromSmiles(v[0])) < 4:
                keep.append(s)
    m = benchmark(keep[:10000], corpus_canon, None)
    print(json.dumps({"gen": sys.argv[1], "drawn": drawn, **{k: m.get(k) for k in KEYS},
                      "s": time.time() - t}))
