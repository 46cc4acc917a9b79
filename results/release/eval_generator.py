"""unique@10k and friends of a generator on 10,000 samples (torch seed 1), no FCD:

    PYTHONPATH=src python results/release/eval_generator.py shipped|PATH/generator.pt
"""

import json
import sys
import time

import torch

from sreinforce.chem import weights
from sreinforce.chem.evaluate import corpus_stats
from sreinforce.chem.metrics import benchmark
from sreinforce.chem.run import _sample_smiles
from sreinforce.chem.vocab import load_corpus

KEYS = ("validity", "unique_1k", "unique_10k", "novelty", "intdiv", "scaffold_share")

if __name__ == "__main__":
    torch.set_num_threads(1)
    path = None if sys.argv[1] == "shipped" else sys.argv[1]
    model, meta = weights.generator(path)
    corpus_canon, _ = corpus_stats(tuple(load_corpus()))
    t = time.time()
    smiles = _sample_smiles(model, 10000, torch.Generator().manual_seed(1))
    m = benchmark(smiles, corpus_canon, None)
    print(json.dumps({"gen": sys.argv[1], "steps": meta.get("steps"),
                      **{k: m[k] for k in KEYS}, "s": time.time() - t}))
