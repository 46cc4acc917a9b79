"""summary.json (issue 16's schema), tables.md and the in-range curves of a 12-run grid, plus
the corpus reference row.

    PYTHONPATH=src python results/release/collect.py [SEEDS [OUT]]

SEEDS (default results/release/masked-b100, the masked recipe's grid of the fourteenth
session) holds the runs, named KIND-ALGO-SEED with KIND recipe, defaults or a probe name, and
wall.txt; OUT (default results/release) gets summary.json, tables.md and
in_range_{recipe,defaults}.png. The earlier grids: ``collect.py results/release/masked-ro0
results/release/masked-ro0`` (reward_out 0 with 80 molecules a step, thirteenth session),
``collect.py results/release/masked-rerun results/release/masked-rerun``
(the masked recipe with reward_out 1, twelfth session), ``collect.py results/release/masked
results/release/masked`` (the masked recipe's first grid, eleventh session) and
``collect.py results/release/seeds results/release/seeds`` (the unmasked recipe).
"""

import json
import sys
from pathlib import Path

import numpy as np

from sreinforce.chem.evaluate import corpus_stats, describe
from sreinforce.chem.metrics import benchmark
from sreinforce.chem.report import plot_in_range
from sreinforce.chem.vocab import load_corpus
from sreinforce.runio import read_csv, read_json

R = Path("results/release")
SEEDS = Path(sys.argv[1]) if len(sys.argv) > 1 else R / "masked-b100"
OUT = Path(sys.argv[2]) if len(sys.argv) > 2 else R
KEYS = ("validity", "unique_1k", "unique_10k", "novelty", "intdiv", "scaffold_share", "fcd",
        "in_range_rdkit", "in_range_predictor", "sa_mean", "qed_mean", "heavy_atoms_mean")
PCT = {"validity", "unique_1k", "unique_10k", "novelty", "in_range_rdkit", "in_range_predictor"}
GOALS = (("in_range_rdkit", 0.90), ("validity", 0.95), ("unique_10k", 0.95), ("novelty", 0.80),
         ("intdiv", 0.85))


def final_flags(record: dict) -> str:
    """The `chem train` flags that made a run's final-fit record (defaults left out)."""
    flags = f"--final-fits {record['fits']}"
    if record.get("generations", 200) != 200:
        flags += f" --final-fit-generations {record['generations']}"
    if record.get("combine"):
        flags += " --final-combine"
        if record["combine"].get("passes") is not None:
            flags += f" --final-combine-passes {record['combine']['passes']}"
    return flags


def runs() -> list[dict]:
    wall = {}
    if (SEEDS / "wall.txt").exists():
        for line in (SEEDS / "wall.txt").read_text().split("\n"):
            if line.strip():
                name, sec = line.split()
                wall[name] = int(sec)
    out = []
    for d in sorted(SEEDS.iterdir()):
        if not (d / "summary.json").exists():
            continue
        s = read_json(d / "summary.json")
        c = read_json(d / "config.json")["config"]
        flags = d.name.split("-")[0]  # recipe, defaults or probe
        run = {"algo": s["algo"], "seed": c["seed"], "flags": flags, "dir": str(d),
               "seconds": s["finetune_seconds"], "total_seconds": s["total_seconds"],
               "wall_seconds": wall.get(d.name), "before": s["before"], "after": s["after"],
               "capped_total": s["capped_total"], "repeat_penalised": s["repeat_penalised"]}
        if "formula_only" in s:
            run["formula_only"] = s["formula_only"]
            run["fits"] = s["fits"]
        if "final_formula_only" in s:  # --final-fits K (or results/release/final_fits.py)
            run["final_formula_only"] = s["final_formula_only"]
            run["final_fits"] = s["final_fits"]
        out.append(run)
    return out


def corpus_reference(n: int = 10000) -> dict:
    """The corpus itself as a row: n molecules drawn without replacement (seed 0)."""
    from sreinforce.chem import weights

    corpus = load_corpus()
    canon, _ = corpus_stats(tuple(corpus))
    pick = np.random.default_rng(0).choice(len(corpus), size=min(n, len(corpus)), replace=False)
    smiles = [corpus[i] for i in pick]
    predictor, _ = weights.predictor("crippen")
    m, _ = describe(smiles, predictor.predict, canon)
    m.update(benchmark(smiles, canon, tuple(sorted(canon))))
    return m


def fmt(key: str, v) -> str:
    if v is None:
        return "-"
    return f"{100 * v:.1f}" if key in PCT else f"{v:.3f}"


def mean_std(values: list[float], key: str) -> str:
    v = [x for x in values if x is not None]
    if not v:
        return "-"
    scale = 100 if key in PCT else 1
    digits = 1 if key in PCT else 3
    return f"{scale * np.mean(v):.{digits}f} ± {scale * np.std(v):.{digits}f}"


def tables(data: dict) -> list[str]:
    rs, refs = data["runs"], data["references"]
    groups = [(f, a) for f in ("recipe", "defaults") for a in ("release", "s-release")]
    present = [(f, a) for f, a in groups if any(r["flags"] == f and r["algo"] == a for r in rs)]
    lines = ["| metric (after; % where a share) | corpus | pretrained | "
             + " | ".join(f"{a} {f} (n={sum(r['flags'] == f and r['algo'] == a for r in rs)})"
                          for f, a in present) + " |",
             "|---|---|---|" + "---|" * len(present)]
    for key in KEYS:
        row = [fmt(key, refs["corpus"].get(key)), fmt(key, refs["pretrained"].get(key))]
        row += [mean_std([r["after"].get(key) for r in rs if r["flags"] == f and r["algo"] == a],
                         key) for f, a in present]
        lines.append(f"| {key} | " + " | ".join(row) + " |")
    row = ["-", "-"] + [mean_std([r["seconds"] / 60 for r in rs if r["flags"] == f
                                  and r["algo"] == a], "minutes") for f, a in present]
    lines.append("| fine-tuning minutes | " + " | ".join(row) + " |")
    row = ["-", "-"] + [mean_std([r["formula_only"]["validity"] for r in rs if r["flags"] == f
                                  and r["algo"] == a and "formula_only" in r], "validity")
                        if a == "s-release" else "-" for f, a in present]
    lines.append("| formulas alone: validity | " + " | ".join(row) + " |")
    row = ["-", "-"] + [mean_std([r["final_formula_only"]["validity"] for r in rs
                                  if r["flags"] == f and r["algo"] == a
                                  and "final_formula_only" in r], "validity")
                        if a == "s-release" else "-" for f, a in present]
    settings = sorted({(r["flags"], final_flags(r["final_fits"])) for r in rs if "final_fits" in r})
    if len({k[1] for k in settings}) == 1:  # one setting for every run
        label = settings[0][1]
    else:
        label = "; ".join(f"{f}: {k}" for f, k in settings)
    lines.append(f"| final formulas alone ({label}): validity | " + " | ".join(row) + " |")
    row = ["-", "-"] + [mean_std([r["final_formula_only"]["in_range_rdkit"] for r in rs
                                  if r["flags"] == f and r["algo"] == a
                                  and "final_formula_only" in r], "in_range_rdkit")
                        if a == "s-release" else "-" for f, a in present]
    lines.append("| final formulas alone: in range | " + " | ".join(row) + " |")
    lines += ["", "Paired per seed, S-ReLeaSE minus ReLeaSE (after fine-tuning):", "",
              "| flags | seed | in range (RDKit) | validity | unique@10k | IntDiv | FCD |",
              "|---|---|---|---|---|---|---|"]
    for f in ("recipe", "defaults"):
        diffs = []
        for seed in sorted({r["seed"] for r in rs}):
            pair = {r["algo"]: r["after"] for r in rs if r["flags"] == f and r["seed"] == seed}
            if len(pair) < 2:
                continue
            d = {k: (None if pair["s-release"][k] is None or pair["release"][k] is None
                     else pair["s-release"][k] - pair["release"][k])
                 for k in ("in_range_rdkit", "validity", "unique_10k", "intdiv", "fcd")}
            diffs.append(d)
            lines.append(f"| {f} | {seed} | " + " | ".join(
                "-" if d[k] is None else (f"{100 * d[k]:+.1f} pp" if k in PCT
                                          else f"{d[k]:+.3f}") for k in d) + " |")
        if diffs:
            m = {k: np.mean([d[k] for d in diffs if d[k] is not None]) for k in diffs[0]}
            lines.append(f"| {f} | mean | " + " | ".join(
                f"{100 * m[k]:+.1f} pp" if k in PCT else f"{m[k]:+.3f}" for k in m) + " |")
    lines += ["", "Goals with the recipe, on every seed (in range >= 90%, validity >= 95%, "
              "unique@10k >= 95%, novelty >= 80%, IntDiv >= 0.85):", "",
              "| run | " + " | ".join(k for k, _ in GOALS) + " | all |",
              "|---|" + "---|" * (len(GOALS) + 1)]
    for r in rs:
        if r["flags"] != "recipe":
            continue
        met = [r["after"][k] >= v for k, v in GOALS]
        lines.append(f"| {r['algo']} seed {r['seed']} | " + " | ".join(
            f"{fmt(k, r['after'][k])} {'yes' if ok else 'NO'}"
            for (k, _), ok in zip(GOALS, met, strict=True))
            + f" | {'yes' if all(met) else 'no'} |")
    return lines


def main() -> None:
    found = runs()
    rs = [r for r in found if r["flags"] in ("recipe", "defaults")]
    if not rs:
        sys.exit(f"no finished runs under {SEEDS}")
    pretrained = next(r["before"] for r in sorted(rs, key=lambda r: (r["seed"], r["algo"])))
    cached = R / "corpus_reference.json"  # the corpus row does not depend on the runs
    if not cached.exists():
        cached.write_text(json.dumps(corpus_reference(), indent=1, sort_keys=True) + "\n")
    corpus = json.loads(cached.read_text())
    data = {"runs": rs, "references": {"pretrained": pretrained, "corpus": corpus},
            "probes": [r for r in found if r["flags"] not in ("recipe", "defaults")]}
    (OUT / "summary.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    for f in ("recipe", "defaults"):
        curves = {f"{r['algo']} seed {r['seed']}": read_csv(Path(r["dir"]) / "iterations.csv")
                  for r in rs if r["flags"] == f}
        if curves:
            plot_in_range(OUT / f"in_range_{f}.png", curves)
    (OUT / "tables.md").write_text("\n".join(tables(data)) + "\n")
    print((OUT / "tables.md").read_text())


if __name__ == "__main__":
    main()
