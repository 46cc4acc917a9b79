"""Figures and report.md of a `sreinforce chem train` run."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sreinforce.runio import read_csv, read_json


def _curve(rows: list[dict], key: str) -> tuple[np.ndarray, np.ndarray]:
    pts = [(int(r["iteration"]), float(r[key])) for r in rows if r.get(key) not in (None, "")]
    return np.array([p[0] for p in pts]), np.array([p[1] for p in pts])


def _plot_pair(path: Path, runs: dict[str, list[dict]], keys: tuple[str, str],
               titles: tuple[str, str], xlabel: str, ylabel: str, scale: float = 1.0) -> None:
    """Two panels side by side, one curve per run for each of ``keys`` (iterations.csv)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for name, rows in runs.items():
        for ax, key in zip(axes, keys, strict=True):
            x, y = _curve(rows, key)
            ax.plot(x, scale * y, label=name)
    for ax, title in zip(axes, titles, strict=True):
        ax.set_title(title)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_rewards(path: Path, runs: dict[str, list[dict]]) -> None:
    _plot_pair(path, runs, ("policy_reward", "monitor_reward"),
               ("mean reward of the policy-gradient batches",
                "mean reward of the monitoring samples"),
               "iteration (15 policy steps each)", "reward")


def plot_in_range(path: Path, runs: dict[str, list[dict]]) -> None:
    """Share of valid monitoring molecules in range (predictor) and validity per iteration."""
    _plot_pair(path, runs, ("monitor_in_range", "monitor_valid"),
               ("in 1 < logP < 4 (predictor), % of valid monitoring molecules",
                "valid, % of monitoring molecules"), "iteration", "%", scale=100.0)


def draw_grid(path: Path, smiles: list[str], n: int = 12, per_row: int = 4) -> int:
    """The first ``n`` valid molecules of ``smiles`` drawn by RDKit into one PNG, legend =
    Crippen logP; returns how many were drawn (none: no file)."""
    from rdkit.Chem import Draw

    from sreinforce.chem.molecules import crippen_logp, parse

    mols, legends = [], []
    for s in smiles:
        mol = parse(s)
        if mol is not None:
            mols.append(mol)
            legends.append(f"logP {crippen_logp(s):.2f}")
        if len(mols) == n:
            break
    if mols:
        img = Draw.MolsToGridImage(mols, molsPerRow=per_row, subImgSize=(250, 200),
                                   legends=legends)
        img.save(str(path))
    return len(mols)


def plot_logp(path: Path, before: list[dict], after: list[dict], low: float, high: float,
              title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    bins = np.linspace(-4, 10, 57)
    for ax, key, name in zip(axes, ("predicted_logp", "crippen_logp"),
                             ("predictor logP", "RDKit Crippen logP"), strict=True):
        for rows, label in ((before, "pretrained"), (after, "fine-tuned")):
            v = [r[key] for r in rows if r["valid"]]
            ax.hist(np.clip(v, bins[0], bins[-1]), bins=bins, alpha=0.55, label=label,
                    density=True)
        ax.axvspan(low, high, color="green", alpha=0.08)
        ax.set_xlabel(name)
        ax.legend()
    axes[0].set_ylabel("density (valid molecules)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(out: Path, summary: dict[str, Any], rows: list[dict], before: list[dict],
                 after: list[dict], config: Any, compare: Path | None = None) -> None:
    runs = {config.algo: rows}
    if compare is not None and (compare / "iterations.csv").exists():
        other = read_json(compare / "config.json")["config"]["algo"]
        runs = {other: read_csv(compare / "iterations.csv"), config.algo: rows}
    plot_rewards(out / "reward.png", runs)
    plot_in_range(out / "in_range.png", runs)
    draw_grid(out / "molecules_before.png", [r["smiles"] for r in before])
    draw_grid(out / "molecules_after.png", [r["smiles"] for r in after])
    plot_logp(out / "logp.png", before, after, config.logp_low, config.logp_high,
              f"{config.algo}, predictor: {config.predictor}")
    b, a = summary["before"], summary["after"]
    lines = [f"# {config.algo} run ({config.predictor} predictor)", "",
             f"{config.n_iterations} iterations x {config.n_policy} policy steps x "
             f"{config.n_policy_replay} molecules; {config.n_to_generate} monitoring molecules "
             f"per iteration, {b['n']} per evaluation (MOSES definitions, docs/chem.md); "
             f"fine-tuning took {summary['finetune_seconds'] / 60:.1f} min.", "",
             "| metric | pretrained | fine-tuned |", "|---|---|---|"]
    lines += metric_rows({"pretrained": b, "fine-tuned": a})
    lines += ["", "Goals (fine-tuned molecules):", ""] + goal_lines(summary)
    lines += ["", f"Corpus mean heavy atoms: {summary['corpus_heavy_atoms_mean']:.2f}. "
              f"Final policy reward (mean of the last 5 iterations): "
              f"{summary['final_reward']:.2f}; max {summary['max_policy_reward']:.2f}. "
              f"Capped replay slots: {summary['capped_total']}. Share of steps whose state "
              f"changed (fine-tuned valid samples): {summary['state_changed_share']:.1%}.", "",
              "![reward](reward.png)", "", "![in range](in_range.png)", "",
              "![logP](logp.png)", "", "Pretrained generator:", "",
              "![before](molecules_before.png)", "", "Fine-tuned:", "",
              "![after](molecules_after.png)", "", "Sample molecules:", ""]
    lines += [f"- `{s}`" for s in summary["sample_molecules"][:10]]
    if "formulas_first_three" in summary:
        lines += ["", "Formulas (log pi before the softmax) of the first three tokens:", ""]
        lines += [f"- {k}: `{v}`" for k, v in summary["formulas_first_three"].items()]
        s = summary["formula_only"]
        lines += ["", f"Formulas alone ({s['n']} molecules, state '{config.state}'): validity "
                  f"{s['validity']:.1%}, unique {s['uniqueness']:.1%}, in range (RDKit) "
                  f"{s['in_range_rdkit']:.1%}, mean reward {s['mean_reward']:.2f}. Examples:",
                  ""]
        lines += [f"- `{m}`" for m in summary["formula_only_molecules"][:5]]
    if "final_formula_only" in summary:
        s, f = summary["final_formula_only"], summary["final_fits"]
        lines += ["", final_fits_line(f) + f" alone ({s['n']} molecules): validity "
                  f"{s['validity']:.1%}, unique {s['uniqueness']:.1%}, in range (RDKit) "
                  f"{s['in_range_rdkit']:.1%}. Examples:", ""]
        lines += [f"- `{m}`" for m in summary["final_formula_only_molecules"][:5]]
    (out / "report.md").write_text("\n".join(lines) + "\n")


PERCENT = ("validity", "unique_1k", "unique_10k", "uniqueness", "novelty", "in_range_rdkit",
           "in_range_predictor")
NUMBERS = ("intdiv", "scaffold_share", "fcd", "sa_mean", "qed_mean", "heavy_atoms_mean",
           "crippen_logp_mean", "predicted_logp_mean", "mean_reward")


def final_fits_line(f: dict[str, Any]) -> str:
    """How a run's final formulas were made, from its ``final_fits`` record."""
    key, what = (("candidates_score", "valid and distinct") if "candidates_score" in f
                 else ("candidates_validity", "validity"))
    c = f.get("combine")
    return (f"Final formulas ({f['fits']} refits of {f['generations']} generations on the "
            f"fine-tuned generator, kept by {what}: "
            f"{', '.join(f'{v:.1%}' for v in f[key])}"
            + (f"; combined, {len(c['swaps'])} formulas swapped in: {c['start']:.1%} -> "
               f"{c['end']:.1%}" if c else "") + "; final_formulas.json)")


def _fmt(key: str, value: Any) -> str:
    if value is None:
        return "-"
    return f"{value:.1%}" if key in PERCENT else f"{value:.3f}"


def metric_rows(columns: dict[str, dict[str, Any]]) -> list[str]:
    """Table rows, one per metric present in the first column."""
    first = next(iter(columns.values()))
    return [f"| {key} | " + " | ".join(_fmt(key, c.get(key)) for c in columns.values()) + " |"
            for key in PERCENT + NUMBERS if key in first]


GOALS = (("in_range_rdkit", ">=", 0.90), ("validity", ">=", 0.80), ("uniqueness", ">=", 0.90),
         ("novelty", ">=", 0.80))


def goals(summary: dict[str, Any]) -> list[tuple[str, str, bool]]:
    """The issue's goals on the fine-tuned molecules: (goal, measured, met)."""
    a = summary["after"]
    out = [(f"{k} {op} {v:.0%}", f"{a[k]:.1%}", a[k] >= v) for k, op, v in GOALS]
    gap = a["heavy_atoms_mean"] - summary["corpus_heavy_atoms_mean"]
    out.append(("heavy atoms within 3 of the corpus "
                 f"({summary['corpus_heavy_atoms_mean']:.1f})",
                 f"{a['heavy_atoms_mean']:.1f} ({gap:+.1f})", abs(gap) <= 3))
    return out


def goal_lines(summary: dict[str, Any]) -> list[str]:
    lines = ["| goal | measured | met |", "|---|---|---|"]
    lines += [f"| {g} | {m} | {'yes' if ok else 'no'} |" for g, m, ok in goals(summary)]
    return lines


def comparison_lines(runs: dict[str, dict[str, Any]]) -> list[str]:
    """One table, a column per run, of the fine-tuned metrics next to the pretrained ones."""
    names = list(runs)
    first = runs[names[0]]
    lines = ["| metric | pretrained | " + " | ".join(names) + " |",
             "|---|---|" + "---|" * len(names)]
    for key in ("validity", "uniqueness", "novelty", "in_range_rdkit", "in_range_predictor"):
        lines.append(f"| {key} | {first['before'][key]:.1%} | "
                     + " | ".join(f"{runs[n]['after'][key]:.1%}" for n in names) + " |")
    for key in ("heavy_atoms_mean", "crippen_logp_mean", "mean_reward"):
        lines.append(f"| {key} | {first['before'][key]:.2f} | "
                     + " | ".join(f"{runs[n]['after'][key]:.2f}" for n in names) + " |")
    for key, label in (("final_reward", "policy reward, last 5 iterations"),
                       ("max_policy_reward", "policy reward, best iteration"),
                       ("capped_total", "capped replay slots"),
                       ("finetune_seconds", "fine-tuning minutes")):
        vals = [runs[n][key] / 60 if key == "finetune_seconds" else runs[n][key] for n in names]
        lines.append(f"| {label} | - | " + " | ".join(f"{v:.2f}" if isinstance(v, float)
                                                        else str(v) for v in vals) + " |")
    return lines


def combine(out: Path, runs: dict[str, Path]) -> dict[str, Any]:
    """Several run directories into one summary.json and one reward.png (all curves)."""
    from sreinforce.runio import write_json

    summaries = {name: read_json(d / "summary.json") for name, d in runs.items()}
    plot_rewards(out / "reward.png", {name: read_csv(d / "iterations.csv")
                                      for name, d in runs.items()})
    combined = {name: {**s, "goals": [{"goal": g, "measured": m, "met": ok}
                                      for g, m, ok in goals(s)]}
                for name, s in summaries.items()}
    write_json(out / "summary.json", combined)
    return combined
