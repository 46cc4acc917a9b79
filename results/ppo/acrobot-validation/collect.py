"""summary.json of the ppo-acrobot validation probe: per seed, the S-PPO network, the online
formula tuned and validated on 30 episodes (the runs as trained) and on 100
(`--sr-tune-validation-episodes 100`, the same trained runs retuned), and the final formula.

    python results/ppo/acrobot-validation/collect.py RUNS30 RUNS100 [OUT]

RUNS30 / RUNS100: `sreinforce experiment` directories (ppo-acrobot/s-ppo/seedN inside)."""

import json
import sys
from pathlib import Path

a, b = Path(sys.argv[1]), Path(sys.argv[2])
out = Path(sys.argv[3]) if len(sys.argv) > 3 else Path(__file__).parent / "summary.json"
rows = []
for seed in range(5):
    s30 = json.loads((a / f"ppo-acrobot/s-ppo/seed{seed}/summary.json").read_text())
    s100 = json.loads((b / f"ppo-acrobot/s-ppo/seed{seed}/summary.json").read_text())
    row = {"seed": seed, "nn_eval_greedy": s30["nn_eval_greedy"]["mean"],
           "nn_eval_greedy_100": s100["nn_eval_greedy"]["mean"]}
    for key, s in (("validation_30", s30), ("validation_100", s100)):
        t = s["sr_tune"]
        row[key] = {"symbolic_eval_greedy": s["symbolic_eval_greedy"]["mean"],
                    "kept": t["kept"], "validation_before": t["validation_before"],
                    "validation_after": t["validation_after"],
                    "tuning_before": t["return_before"], "tuning_after": t["return_after"]}
    final = s100.get("final_formula_eval_greedy")
    row["final_formula_eval_greedy"] = final["mean"] if final else None
    rows.append(row)
mean = lambda k, sub=None: sum((r[sub][k] if sub else r[k]) for r in rows) / len(rows)  # noqa
summary = {"runs": rows,
           "mean": {"nn_eval_greedy": mean("nn_eval_greedy"),
                    "online_validation_30": mean("symbolic_eval_greedy", "validation_30"),
                    "online_validation_100": mean("symbolic_eval_greedy", "validation_100")}}
if all(r["final_formula_eval_greedy"] is not None for r in rows):
    summary["mean"]["final_formula"] = mean("final_formula_eval_greedy")
out.write_text(json.dumps(summary, indent=2) + "\n")
print(json.dumps(summary["mean"]))
