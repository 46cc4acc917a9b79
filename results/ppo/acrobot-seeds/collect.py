"""summary.json of the ppo-acrobot ten-seed probe: S-PPO's greedy network against PPO's on
seeds 0-9, paired, for the default preset and for each variant run on the same seeds.

    python results/ppo/acrobot-seeds/collect.py PPO=DIR,DIR S-PPO=DIR,DIR [NAME=DIR ...]

Each DIR is a `sreinforce experiment` directory (ppo-acrobot/<algo>/seedN inside); a seed is
read from the first DIR of its list that holds it (a finished run: summary.json). PPO, the
reference of the pairing, needs every seed; a variant is paired on the seeds it has. Groups
already in summary.json are kept (a NAME given again is remade), and without PPO=DIR the
reference is summary.json's PPO group, so a variant can be added after its runs' directories
are gone."""

import json
import math
import sys
from pathlib import Path

SEEDS = range(10)


def read(dirs: list[Path], algo: str, seed: int) -> dict | None:
    for d in dirs:
        path = d / f"ppo-acrobot/{algo}/seed{seed}/summary.json"
        if path.exists():
            s = json.loads(path.read_text())
            sym = s.get("symbolic_eval_greedy")
            return {"network": s["nn_eval_greedy"]["mean"],
                    "online_formula": sym["mean"] if sym else None,
                    "is_rollouts": s.get("is_rollouts"), "dir": str(path.parent)}
    return None


def paired(a: list[float], b: list[float]) -> dict:
    d = [x - y for x, y in zip(a, b, strict=True)]
    m = sum(d) / len(d)
    se = math.sqrt(sum((x - m) ** 2 for x in d) / (len(d) - 1) / len(d))
    return {"mean": m, "se": se, "met": m >= -se, "per_seed": d}


groups = {}
for arg in sys.argv[1:]:
    name, _, dirs = arg.rpartition("=")
    groups[name] = [Path(p) for p in dirs.split(",")]
algo = {name: "ppo" if name == "PPO" else "s-ppo" for name in groups}
runs = {name: {s: r for s in SEEDS if (r := read(dirs, algo[name], s))}
        for name, dirs in groups.items()}
SUMMARY = Path(__file__).parent / "summary.json"
kept = json.loads(SUMMARY.read_text())["groups"] if SUMMARY.exists() else {}
if "PPO" not in runs and "PPO" in kept:
    runs = {"PPO": {r["seed"]: r for r in kept["PPO"]["runs"]}} | runs
if len(runs.get("PPO", {})) < len(SEEDS):
    raise SystemExit("PPO needs seeds 0-9")
ref = {s: r["network"] for s, r in runs["PPO"].items()}
out = {"seeds": list(SEEDS), "groups": {k: v for k, v in kept.items() if k not in runs}}
for name, by_seed in runs.items():
    seeds = sorted(by_seed)
    rows = [dict(by_seed[s], seed=s) for s in seeds]
    net = [r["network"] for r in rows]
    g = {"seeds": seeds, "network_per_seed": net, "network_mean": sum(net) / len(net),
         "runs": rows}
    sym = [r["online_formula"] for r in rows]
    if all(v is not None for v in sym):
        g["online_formula_per_seed"] = sym
        g["online_formula_mean"] = sum(sym) / len(sym)
    line = f"{name:10s} seeds {len(seeds):2d}  network {g['network_mean']:7.2f}"
    if "online_formula_mean" in g:
        line += f"  online formula {g['online_formula_mean']:7.2f}"
    if name != "PPO":
        g["paired_vs_ppo"] = paired(net, [ref[s] for s in seeds])
        p = g["paired_vs_ppo"]
        line += f"  paired {p['mean']:+.2f} +- {p['se']:.2f}"
        if seeds == list(SEEDS):
            g["paired_vs_ppo_seeds_0_4"] = p5 = paired(net[:5], [ref[s] for s in range(5)])
            line += f" (seeds 0-4: {p5['mean']:+.2f} +- {p5['se']:.2f})"
    out["groups"][name] = g
    print(line)
order = [*kept, *(n for n in runs if n not in kept)]
out["groups"] = {k: out["groups"][k] for k in order}
SUMMARY.write_text(json.dumps(out, indent=2) + "\n")
