"""Per-seed table and issue-13 goals of a PPO / S-PPO grid (results/ppo/README.md):

    python results/ppo/per_seed.py GRID_DIR [OTHER_GRID_DIR]

GRID_DIR is an `sreinforce experiment --algos ppo,s-ppo` directory (<preset>/<algo>/seed<N>/).
Prints, per preset and algo, the greedy network (`nn_eval_greedy`), the online formula
(`symbolic_eval_greedy`, S-PPO) and the final formula (`final_formula_eval_greedy`), 100
episodes on env seeds 10000+i, then the goals, then, for the presets with `keep_best_every`, the
last network's greedy return beside the kept one's. With OTHER_GRID_DIR it also counts the runs
whose training bytes (metrics.csv, updates.csv and, for S-PPO, sr_fits.csv) are the same in
both.
"""

import json
import sys
from pathlib import Path

import numpy as np

PRESETS = ("ppo-cartpole", "ppo-acrobot", "ppo-lunarlander", "ppo-pendulum", "ppo-mountaincar")
NETWORK = {"ppo-cartpole": 500.0, "ppo-acrobot": -75.0, "ppo-lunarlander": 250.0,
           "ppo-pendulum": -200.0, "ppo-mountaincar": 85.0}
FORMULA = {  # "S-PPO formula alone"
    "ppo-cartpole": ("500 on every seed", lambda v: min(v) >= 500.0),
    "ppo-acrobot": ("mean >= -80", lambda v: np.mean(v) >= -80.0),
    "ppo-lunarlander": (">= 200 on 4 of 5 seeds", lambda v: sum(x >= 200 for x in v) >= 4),
    "ppo-pendulum": ("mean >= -200", lambda v: np.mean(v) >= -200.0),
    "ppo-mountaincar": ("mean >= 85", lambda v: np.mean(v) >= 85.0),
}


def load(root: Path, preset: str, algo: str) -> list[dict]:
    return [json.loads((d / "summary.json").read_text())
            for d in sorted((root / preset / algo).glob("seed*"), key=lambda p: int(p.name[4:]))
            if (d / "summary.json").exists()]


def col(runs: list[dict], key: str) -> list[float]:
    return [r[key]["mean"] for r in runs if r.get(key)]


def cell(v: list[float]) -> str:
    return ", ".join(f"{x:.1f}" for x in v) + f" ({np.mean(v):.1f})" if v else "-"


def main(root: Path, other: Path | None) -> None:
    print("| preset | algo | network, seeds 0-4 | online formula | final formula | wall s "
          "(train + final) |")
    print("|---|---|---|---|---|---|")
    goals = []
    for preset in PRESETS:
        for algo in ("ppo", "s-ppo"):
            runs = load(root, preset, algo)
            if not runs:
                continue
            wall = sum(r["wall_seconds"] + r.get("final_distill_seconds", 0) for r in runs)
            print(f"| {preset} | {algo} | {cell(col(runs, 'nn_eval_greedy'))} | "
                  f"{cell(col(runs, 'symbolic_eval_greedy'))} | "
                  f"{cell(col(runs, 'final_formula_eval_greedy'))} | {wall:.0f} |")
        ppo, sppo = (col(load(root, preset, a), "nn_eval_greedy") for a in ("ppo", "s-ppo"))
        online = col(load(root, preset, "s-ppo"), "symbolic_eval_greedy")
        final = col(load(root, preset, "s-ppo"), "final_formula_eval_greedy")
        if len(ppo) == len(sppo) == 5:
            d = np.array(sppo) - np.array(ppo)
            text, test = FORMULA[preset]
            net_met = min(np.mean(ppo), np.mean(sppo)) >= NETWORK[preset]
            goals.append(f"| {preset} | {np.mean(ppo):.1f} / {np.mean(sppo):.1f} "
                         f"(goal {NETWORK[preset]:g}): {'met' if net_met else 'MISSED'}"
                         f" | {text}: online {'met' if test(online) else 'MISSED'}, final "
                         f"{'met' if final and test(final) else 'MISSED'} | "
                         f"{d.mean():+.2f} +- {d.std(ddof=1) / np.sqrt(len(d)):.2f} |")
    print("\n| preset | network mean PPO / S-PPO | formula | S-PPO - PPO network (SE) |")
    print("|---|---|---|---|")
    print("\n".join(goals))
    kept = []
    for preset in PRESETS:
        for algo in ("ppo", "s-ppo"):
            runs = [r for r in load(root, preset, algo) if r.get("keep_best")]
            if runs:
                last = [(r["keep_best"]["last_nn_eval_greedy"] or r["nn_eval_greedy"])["mean"]
                        for r in runs]
                at = ", ".join(str(r["keep_best"]["update"]) for r in runs)
                kept.append(f"| {preset} | {algo} | {cell(last)} | "
                            f"{cell(col(runs, 'nn_eval_greedy'))} | {at} |")
    if kept:
        print("\n| preset | algo | last network | kept network (keep_best) | kept update |")
        print("|---|---|---|---|---|")
        print("\n".join(kept))
    if other is not None:
        same = total = 0
        for d in sorted(root.glob("*/*/seed*")):
            o = other / d.relative_to(root)
            if not (o / "metrics.csv").exists():
                continue
            files = ["metrics.csv", "updates.csv"] + (["sr_fits.csv"] if "s-ppo" in d.parts
                                                      else [])
            total += 1
            same += all((d / f).read_bytes() == (o / f).read_bytes() for f in files)
        print(f"\nSame training bytes as {other}: {same} of {total} runs.")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]) if len(sys.argv) > 2 else None)
