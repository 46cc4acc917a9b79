"""S-ReLeaSE's (and ReLeaSE's) final formulas on the committed runs, as --final-fits K would
make them at the end of the run (`sreinforce.chem.final`), without retraining: each run's
fine-tuned generator (generator_finetuned.pt, written by every run; not committed) is the
teacher. Adds `final_formula_only` and `final_fits` to the run's summary.json and writes
final_formulas.json, as a run with the flag does.

    PYTHONPATH=src python results/release/final_fits.py K RUN_DIR [RUN_DIR ...]
        [--set final_fit_molecules=100 --set final_dagger=1 ...] [--probe OUT.json]

With ``--probe`` the run directories are left as they are and each run's record (with its
formula-only metrics) is appended to OUT.json: a probe of other final-fit settings.
"""

import argparse
import json
from pathlib import Path

import torch

from sreinforce.chem import weights
from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.evaluate import corpus_stats, describe
from sreinforce.chem.final import final_fits
from sreinforce.chem.vocab import TOKENS, load_corpus
from sreinforce.runio import write_json

torch.set_num_threads(1)
ap = argparse.ArgumentParser()
ap.add_argument("k", type=int)
ap.add_argument("dirs", nargs="+", type=Path)
ap.add_argument("--set", action="append", default=[], metavar="KEY=INT")
ap.add_argument("--probe", type=Path)
args = ap.parse_args()
k, dirs = args.k, args.dirs
overrides = {kv.split("=")[0]: int(kv.split("=")[1]) for kv in args.set}
overrides = {k: bool(v) if k == "final_combine" else v for k, v in overrides.items()}
canon, _ = corpus_stats(tuple(load_corpus()))
for d in dirs:
    raw = json.loads((d / "config.json").read_text())["config"]
    raw["sr_functions"] = tuple(raw["sr_functions"])
    config = ReleaseConfig(**{**raw, **overrides, "final_fits": k}).validate()
    model, _ = weights.generator(d / "generator_finetuned.pt")
    model.grammar = config.grammar_mask  # a setting of the run, not saved with the weights
    predictor, _ = weights.predictor(config.predictor)
    policy, smiles, record = final_fits(model, config, print)
    m, rows = describe(smiles, predictor.predict, canon, config.logp_low, config.logp_high)
    if args.probe:
        old = json.loads(args.probe.read_text()) if args.probe.exists() else []
        write_json(args.probe, old + [{"run": str(d), "settings": overrides,
                                       "final_formula_only": m, **record}])
        print(json.dumps({"run": str(d), "validity": m["validity"], **record}))
        continue
    write_json(d / "final_formulas.json", {
        "tokens": list(TOKENS), "state": config.state, **record,
        "final": [e.to_json() for e in policy.formulas],
        "final_bounds": None if policy.bounds is None else policy.bounds.tolist()})
    summary = json.loads((d / "summary.json").read_text())
    summary.update(final_formula_only=m, final_fits=record,
                   final_formula_only_molecules=[r["smiles"] for r in rows if r["valid"]][:20])
    write_json(d / "summary.json", summary)
    print(json.dumps({"run": str(d), "validity": m["validity"], **record}))
