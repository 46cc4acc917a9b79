import sys, time
import numpy as np, torch
from sreinforce.distill import fit_one, sr_seed
from sreinforce.chem import weights
from sreinforce.chem.molecules import is_valid
from sreinforce.chem.symbolic_policy import SymbolicTokenPolicy
from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.train import finished_smiles, nn_sample, sr_data
from sreinforce.symbolic.expression import Expression
torch.set_num_threads(1)
model, _ = weights.generator(None)
gen = torch.Generator().manual_seed(123)
valid = []
while len(valid) < 250:
    seqs, _ = nn_sample(model, 100, gen)
    valid += [s for s in seqs if is_valid(finished_smiles(s))]
pool = valid[200:]
n = int(sys.argv[1]); gens = int(sys.argv[2])
config = ReleaseConfig(state="grammar", sr_generations=gens)
Xf, Yf, _ = sr_data(model, pool[:n], np.ones(n), config)
# GBM ceiling
from sklearn.ensemble import HistGradientBoostingRegressor
class GB:
    def __init__(s): s.m=[HistGradientBoostingRegressor(max_iter=100, random_state=0).fit(Xf, Yf[:,k]) for k in range(45)]
    def log_probs(s, X):
        z=np.stack([m.predict(X) for m in s.m],1); z=np.clip(z, Yf.min(0), Yf.max(0)); z-=z.max(1,keepdims=True); return z-np.log(np.exp(z).sum(1,keepdims=True))
gb = GB()
pol = SymbolicTokenPolicy([Expression.from_json(fit_one({"params": config.sr_params(), "seed": sr_seed(0,5,k), "X": Xf, "y": Yf[:,k], "warm": None})["expression"]) for k in range(45)], "grammar", np.stack([Yf.min(0), Yf.max(0)]))
for name, p in (("gbm", gb), ("sr", pol)):
    for T in (1.0, 0.7, 0.5):
        orig = p.log_probs
        tp = SymbolicTokenPolicy(pol.formulas, "grammar")
        tp.log_probs = (lambda X, o=orig, T=T: (lambda z: z - np.log(np.exp(z).sum(1, keepdims=True)))((o(X) / T) - (o(X) / T).max(1, keepdims=True)))
        s, _ = tp.sample(500, 100, np.random.default_rng(0))
        sm = [finished_smiles(x) for x in s]
        ok = [x for x in sm if is_valid(x)]
        print(n, gens, name, T, f"valid {len(ok)/500:.3f} unique {len(set(ok))/max(len(ok),1):.3f}", flush=True)
