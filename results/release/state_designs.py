"""Measure each state design of S-ReLeaSE's formulas on the shipped generator (issue 16).

For each design and fit size N: sample N valid molecules from the pretrained generator, fit the
45 SRs (the run's settings, `ReleaseConfig.sr_params`, 3 SR seeds: those of fits at iterations
5, 10, 15) on their states -> log pi_theta, then report the held-out median R2 (200 other
valid molecules), the held-out KL(pi_theta || pi_sym) and the validity of 1,000 molecules
sampled from pi_sym alone (formulas clipped to their fitted range, the default `sr_bounds`).

    PYTHONPATH=src python results/release/state_designs.py OUT.json [design:N[:generations] ...]
"""

import json
import sys
import time

import numpy as np
import torch

from sreinforce.chem import weights
from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.molecules import is_valid
from sreinforce.chem.symbolic_policy import SymbolicTokenPolicy
from sreinforce.chem.train import finished_smiles, nn_sample, sr_data
from sreinforce.distill import fit_one, r2_score, sr_seed
from sreinforce.symbolic.expression import Expression

torch.set_num_threads(1)
out = sys.argv[1]
cases = sys.argv[2:] or ["fingerprint:10", "grammar:10", "grammar+fingerprint:10",
                         "grammar:50", "grammar+fingerprint:50", "fingerprint:50"]
model, _ = weights.generator(None)
gen = torch.Generator().manual_seed(123)
valid = []
while len(valid) < 250:
    seqs, _ = nn_sample(model, 100, gen)
    valid += [s for s in seqs if is_valid(finished_smiles(s))]
held, pool = valid[:200], valid[200:]
results = []
for case, sr_it in ((c, it) for c in cases for it in (5, 10, 15)):
    design, n, *gens = case.split(":")
    n = int(n)
    config = ReleaseConfig(state=design, seed=0, sr_generations=int(gens[0]) if gens else 50)
    t0 = time.process_time()
    Xf, Yf, info = sr_data(model, pool[:n], np.ones(n), config)
    fits = [fit_one({"params": config.sr_params(), "seed": sr_seed(0, sr_it, k), "X": Xf,
                     "y": Yf[:, k], "warm": None}) for k in range(Yf.shape[1])]
    fit_cpu = time.process_time() - t0
    exprs = [Expression.from_json(f["expression"]) for f in fits]
    X, Y, _ = sr_data(model, held, np.ones(len(held)), config)
    r2 = [r2_score(Y[:, k], np.broadcast_to(np.asarray(e.evaluate(X), float), (len(X),)))
          for k, e in enumerate(exprs)]
    policy = SymbolicTokenPolicy(exprs, design, np.stack([Yf.min(0), Yf.max(0)]))
    lp = policy.log_probs(X)
    kl = float(np.mean(np.sum(np.exp(Y) * (Y - lp), axis=1)))
    t1 = time.process_time()
    sampled, _ = policy.sample(1000, model.config.max_length, np.random.default_rng(0))
    smiles = [finished_smiles(s) for s in sampled]
    ok = [s for s in smiles if is_valid(s)]
    row = {"design": design, "fit_molecules": n, "sr_generations": config.sr_generations,
           "sr_fit_iteration": sr_it, "fit_rows": info["rows"],
           "held_rows": len(X), "held_r2_median": float(np.median(r2)),
           "held_kl_nn_to_sym": kl, "fit_cpu_seconds": fit_cpu,
           "sample_cpu_seconds": time.process_time() - t1, "formula_only_n": len(smiles),
           "formula_only_validity": len(ok) / len(smiles),
           "formula_only_unique": len(set(ok)) / max(len(ok), 1),
           "examples": ok[:10], "end_formula": str(exprs[1])}
    print(json.dumps(row), flush=True)
    results.append(row)
    with open(out, "w") as f:
        json.dump(results, f, indent=1)
