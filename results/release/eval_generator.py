"""unique@10k and friends of a generator on 10,000 samples (torch seed 1), no FCD:

    PYTHONPATH=src python results/release/eval_generator.py shipped|PATH/generator.pt [--grammar]

``--grammar``: each token drawn from the tokens the grammar mask permits (chem/grammar.py,
`allowed_next`).
"""

import json
import sys
import time

import torch

from sreinforce.chem import weights
from sreinforce.chem.evaluate import corpus_stats
from sreinforce.chem.metrics import benchmark
from sreinforce.chem.train import finished_smiles
from sreinforce.chem.vocab import load_corpus

KEYS = ("validity", "unique_1k", "unique_10k", "novelty", "intdiv", "scaffold_share")

if __name__ == "__main__":
    torch.set_num_threads(1)
    path = None if sys.argv[1] == "shipped" else sys.argv[1]
    model, meta = weights.generator(path)
    corpus_canon, _ = corpus_stats(tuple(load_corpus()))
    t = time.time()
    grammar = "--grammar" in sys.argv[2:]
    seqs, mask = model.sample(10000, torch.Generator().manual_seed(1), grammar=grammar)
    smiles = [finished_smiles(row[m]) for row, m in zip(seqs, mask, strict=True)]
    m = benchmark(smiles, corpus_canon, None)
    print(json.dumps({"gen": sys.argv[1], "grammar": grammar, "steps": meta.get("steps"),
                      **{k: m[k] for k in KEYS}, "s": time.time() - t}))
