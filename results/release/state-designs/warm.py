"""Warm-started fits: 10 successive fits of the grammar-state formulas on 10 fresh molecules each
(the pretrained generator as teacher, as the 10 fits of a run), each output's GP started from its
previous Pareto front (`Distiller(warm_start=True)`) or cold; validity of 500 molecules sampled
from the formulas alone after each fit.

    PYTHONPATH=src python results/release/state-designs/warm.py warm|cold
"""

import sys

import numpy as np
import torch

from sreinforce.chem import weights
from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.molecules import is_valid
from sreinforce.chem.train import distiller, finished_smiles, nn_sample, sr_data

torch.set_num_threads(1)
mode = sys.argv[1]
model, _ = weights.generator(None)
gen = torch.Generator().manual_seed(7)
config = ReleaseConfig(algo="s-release", state="grammar", sr_start=1, sr_every=1, sr_sync=True)
dist, bounds = distiller(config)
dist.warm_start = mode == "warm"
for t in range(1, 11):
    seqs, _ = nn_sample(model, 10, gen)
    ok = [s for s in seqs if is_valid(finished_smiles(s))]
    X, Y, info = sr_data(model, ok, np.ones(len(ok)), config)
    bounds.append(np.stack([Y.min(axis=0), Y.max(axis=0)]))
    dist.fit(t, X, Y, info)
    dist.install(t)
    sampled, _ = dist.policy.sample(500, 100, np.random.default_rng(0))
    v = np.mean([is_valid(finished_smiles(s)) for s in sampled])
    print(mode, t, f"valid {v:.3f}", flush=True)
