"""Per-seed table of S-PPO experiments: without and with online selection by return.

    python results/ppo/online-selection/collect.py "LABEL=DIR[,DIR...]" ["LABEL=DIR,..." ...]

Reads DIR/<preset>/s-ppo/seed<N>/summary.json of every directory of every label and writes
summary.json and table.md beside this script (greedy returns on env seeds 10000+i, 100
episodes, as the runs wrote them; a label's row is left out where it has no run of a preset).
"""

import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
KEYS = ("nn_eval_greedy", "symbolic_eval_greedy")


def runs(roots: str) -> dict:
    out: dict = {}
    files = [f for root in roots.split(",") for f in Path(root).glob("*/s-ppo/seed*/summary.json")]
    for f in sorted(files):
        d = json.loads(f.read_text())
        preset, seed = f.parts[-4], int(f.parts[-2][4:])
        out.setdefault(preset, {})[seed] = {**{k: round(d[k]["mean"], 2) for k in KEYS},
                                            "seconds": round(d["wall_seconds"], 1)}
    return out


def main(specs: list[str]) -> None:
    data = {label: runs(dirs) for label, _, dirs in (s.partition("=") for s in specs)}
    (HERE / "summary.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    lines = ["| preset | flags | network greedy per seed (mean) | online formula greedy per seed "
             "(mean) | seconds per run (mean) |", "|---|---|---|---|---|"]
    presets = sorted({p for d in data.values() for p in d})
    for preset in presets:
        for label, by_preset in data.items():
            rows = by_preset.get(preset)
            if not rows:
                continue
            seeds = sorted(rows)
            cells = []
            for key in (*KEYS, "seconds"):
                v = [rows[s][key] for s in seeds]
                cells.append(", ".join(f"{x:.1f}" for x in v) + f" ({np.mean(v):.1f})"
                             if key != "seconds" else f"{np.mean(v):.0f}")
            lines.append(f"| {preset} | {label} | " + " | ".join(cells) + " |")
    (HERE / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main(sys.argv[1:])
