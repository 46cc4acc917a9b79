"""The final combine with per-molecule uniforms against the shared stream, on one run's
fine-tuned generator (the S-ReLeaSE recipe's final settings): the kept sets' validity alone
on 1,000 molecules (rng [seed, 19])."""
import json, pickle, sys, time
from pathlib import Path
import numpy as np, torch
from sreinforce.chem import weights, final
from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.symbolic_policy import FormulaCache
torch.set_num_threads(1)
d = Path(sys.argv[1]); pk = Path(sys.argv[2])
raw = json.loads((d / "config.json").read_text())["config"]; raw["sr_functions"] = tuple(raw["sr_functions"])
raw.update(final_fits=6, final_fit_generations=50, final_combine=True, final_combine_passes=2)
config = ReleaseConfig(**raw).validate()
if not pk.exists():
    model, _ = weights.generator(d / "generator_finetuned.pt"); model.grammar = config.grammar_mask
    got = {}
    def grab(policy, cands, max_length, cfg, log, cache=None):
        got["args"] = (policy, cands, max_length); raise KeyboardInterrupt
    orig_combine = final._combine; final._combine = grab
    try:
        final.final_fits(model, config, lambda s: None)
    except KeyboardInterrupt:
        pass
    final._combine = orig_combine; pickle.dump(got["args"], open(pk, "wb"))
policy, cands, max_length = pickle.load(open(pk, "rb"))
orig = final._score
out = {"run": str(d), "candidates": []}
for mode in ("per_molecule", "shared"):
    if mode == "shared":
        final._score = lambda p, n, ml, rng, cache=None, per_molecule=False: orig(p, n, ml, rng, cache, False)
    t = time.perf_counter()
    res = final._combine(policy, cands, max_length, config, lambda s: None, FormulaCache())
    sec = time.perf_counter() - t
    final._score = orig
    _, smiles, diag = orig(res["policy"], 1000, max_length, np.random.default_rng([config.seed, 19]))
    out[mode] = {"start": res["start"], "end": res["end"], "swaps": len(res["swaps"]),
                 "valid_1000": diag["valid"], "seconds": round(sec, 1)}
    print(json.dumps({mode: out[mode]}), flush=True)
print(json.dumps(out))
