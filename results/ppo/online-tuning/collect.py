"""S-PPO's online formula with and without the presets' end-of-run tuning (sr_tune_*).

    python results/ppo/online-tuning/collect.py TUNED_DIR UNTUNED_DIR[,UNTUNED_DIR...]

Reads <dir>/<preset>/s-ppo/seed<N>/ of both experiments (the untuned runs: the preset rows of
results/ppo/online-selection, made before the presets tuned), checks that each pair trained
the same bytes (metrics.csv, updates.csv, sr_fits.csv: tuning happens after the last update),
and writes summary.json and table.md beside this script: greedy returns on env seeds 10000+i
(100 episodes, as the runs wrote them), the issue's formula goals, whether the tuned constants
were kept (validation on 45000+i) and the tuning's seconds.
"""

import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
GOALS = {  # issue 13, "S-PPO formula alone" (symbolic_eval_greedy)
    "ppo-cartpole": ("500 on every seed", lambda v: min(v) >= 500.0),
    "ppo-acrobot": ("mean >= -80", lambda v: np.mean(v) >= -80.0),
    "ppo-lunarlander": (">= 200 on at least 4 of 5 seeds", lambda v: sum(x >= 200 for x in v) >= 4),
    "ppo-pendulum": ("mean >= -200", lambda v: np.mean(v) >= -200.0),
    "ppo-mountaincar": ("mean >= 85", lambda v: np.mean(v) >= 85.0),
}


def runs(roots: str) -> dict:
    return {(d.parts[-3], int(d.name[4:])): d for root in roots.split(",")
            for d in sorted(Path(root).glob("*/s-ppo/seed*")) if (d / "summary.json").exists()}


def main(tuned_root: str, untuned_roots: str) -> None:
    tuned, untuned = runs(tuned_root), runs(untuned_roots)
    out: dict = {}
    for (preset, seed), d in sorted(tuned.items()):
        s = json.loads((d / "summary.json").read_text())
        row = {"nn_eval_greedy": round(s["nn_eval_greedy"]["mean"], 2),
               "symbolic_eval_greedy": round(s["symbolic_eval_greedy"]["mean"], 2),
               "wall_seconds": round(s["wall_seconds"], 1),
               "sr_tune": {k: s["sr_tune"][k] for k in ("return_before", "return_after",
                                                       "validation_before", "validation_after",
                                                       "kept", "evaluations", "seconds")},
               "formula": s["expressions"]}
        base = untuned.get((preset, seed))
        if base is not None:
            b = json.loads((base / "summary.json").read_text())
            row["untuned_symbolic_eval_greedy"] = round(b["symbolic_eval_greedy"]["mean"], 2)
            row["same_training_bytes"] = all(
                (d / f).read_bytes() == (base / f).read_bytes()
                for f in ("metrics.csv", "updates.csv", "sr_fits.csv"))
        out.setdefault(preset, {})[seed] = row
    (HERE / "summary.json").write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    lines = ["| preset | online formula, untuned, per seed (mean) | tuned, per seed (mean) | "
             "goal | met | kept | network greedy (mean) | tuning s (mean) | run s (mean) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for preset, rows in out.items():
        seeds = sorted(rows)

        def cell(key, rows=rows, seeds=seeds):
            v = [rows[s][key] for s in seeds if key in rows[s]]
            return (", ".join(f"{x:.1f}" for x in v) + f" ({np.mean(v):.1f})") if v else "-"
        v = [rows[s]["symbolic_eval_greedy"] for s in seeds]
        goal, test = GOALS[preset]
        kept = sum(rows[s]["sr_tune"]["kept"] for s in seeds)
        nn = np.mean([rows[s]["nn_eval_greedy"] for s in seeds])
        tune_s = np.mean([rows[s]["sr_tune"]["seconds"] for s in seeds])
        run_s = np.mean([rows[s]["wall_seconds"] for s in seeds])
        lines.append(f"| {preset} | {cell('untuned_symbolic_eval_greedy')} | "
                     f"{cell('symbolic_eval_greedy')} | {goal} | "
                     f"{'yes' if test(v) else 'no'} | {kept} of {len(seeds)} | {nn:.1f} | "
                     f"{tune_s:.0f} | {run_s:.0f} |")
    same = [r.get("same_training_bytes") for rows in out.values() for r in rows.values()]
    lines.append("")
    lines.append(f"Same training bytes as the untuned run: {sum(x is True for x in same)} of "
                 f"{len(same)} runs.")
    (HERE / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(*sys.argv[1:])
