import sys, json, collections, time
import numpy as np, torch
from sreinforce.algorithms.distill import fit_one, r2_score
from sreinforce.chem import weights
from sreinforce.chem.molecules import is_valid
from sreinforce.chem.symbolic_policy import SymbolicTokenPolicy
from sreinforce.chem.train import ReleaseConfig, finished_smiles, nn_sample, sr_requests
from sreinforce.symbolic.expression import Expression
torch.set_num_threads(1)
model, _ = weights.generator(None)
gen = torch.Generator().manual_seed(123)
valid = []
while len(valid) < 250:
    seqs, _ = nn_sample(model, 100, gen)
    valid += [s for s in seqs if is_valid(finished_smiles(s))]
held, pool = valid[:100], valid[200:]
n = int(sys.argv[1]); design = sys.argv[2]; gens = int(sys.argv[3])
_, hinfo = sr_requests(model, held, np.ones(len(held)), ReleaseConfig(state=design), 5)
for it in (5, 10, 15):
    config = ReleaseConfig(state=design, seed=0, sr_generations=gens)
    reqs, info = sr_requests(model, pool[:n], np.ones(n), config, iteration=it)
    t=time.process_time()
    exprs = [Expression.from_json(fit_one(r)["expression"]) for r in reqs]
    ft=time.process_time()-t
    Yf = info["Y"]
    for name, b in (("raw", None), ("bounded", np.stack([Yf.min(0), Yf.max(0)]))):
        policy = SymbolicTokenPolicy(exprs, design, b)
        X, Y = hinfo["X"], hinfo["Y"]
        lp = policy.log_probs(X)
        kl = float(np.mean(np.sum(np.exp(Y) * (Y - lp), axis=1)))
        sampled, _ = policy.sample(500, 100, np.random.default_rng(0))
        v = np.mean([is_valid(finished_smiles(s)) for s in sampled])
        print(n, design, gens, it, name, f"valid {v:.3f} kl {kl:.2f} fit {ft:.1f}s", flush=True)
