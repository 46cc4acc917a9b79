"""Molecule-set metrics: validity, uniqueness, novelty, heavy atoms, logP in range."""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np

from sreinforce.chem._rdkit import Chem, Crippen
from sreinforce.chem.molecules import canonical, parse
from sreinforce.chem.vocab import in_alphabet


def describe(smiles: list[str], predict: Callable[[list[str]], np.ndarray],
             corpus_canonical: frozenset[str], low: float = 1.0, high: float = 4.0,
             ) -> tuple[dict[str, float], list[dict]]:
    """Summary metrics and one row per molecule.

    validity: share of the set that RDKit parses and sanitises; uniqueness: distinct canonical
    SMILES / valid; novelty: distinct valid molecules absent from the corpus / distinct valid;
    in_range_rdkit / in_range_predictor: share of valid molecules with low < logP < high.
    """
    rows, canon = [], []
    for s in smiles:
        mol = parse(s) if in_alphabet(s) else None
        row = {"smiles": s, "valid": mol is not None, "crippen_logp": None,
               "predicted_logp": None, "heavy_atoms": None}
        if mol is not None:  # parsed once: canonical() and crippen_logp() would parse again
            canon.append(Chem.MolToSmiles(mol))
            row.update(crippen_logp=float(Crippen.MolLogP(mol)),
                       heavy_atoms=mol.GetNumHeavyAtoms())
        rows.append(row)
    valid = [r for r in rows if r["valid"]]
    if valid:
        for r, p in zip(valid, predict([r["smiles"] for r in valid]), strict=True):
            r["predicted_logp"] = float(p)
    n, nv = len(rows), len(valid)
    distinct = set(canon)
    crip = np.array([r["crippen_logp"] for r in valid])
    pred = np.array([r["predicted_logp"] for r in valid])
    metrics = {
        "n": n,
        "validity": nv / n if n else 0.0,
        "uniqueness": len(distinct) / nv if nv else 0.0,
        "novelty": len(distinct - corpus_canonical) / len(distinct) if distinct else 0.0,
        "heavy_atoms_mean": float(np.mean([r["heavy_atoms"] for r in valid])) if nv else 0.0,
        "in_range_rdkit": float(np.mean((crip > low) & (crip < high))) if nv else 0.0,
        "in_range_predictor": float(np.mean((pred > low) & (pred < high))) if nv else 0.0,
        "crippen_logp_mean": float(crip.mean()) if nv else None,
        "predicted_logp_mean": float(pred.mean()) if nv else None,
    }
    return metrics, rows


@lru_cache(maxsize=4)
def corpus_stats(corpus: tuple[str, ...]) -> tuple[frozenset[str], float]:
    """Canonical SMILES of the corpus and its mean heavy-atom count."""
    canon, heavy = set(), []
    for s in corpus:
        mol = parse(s)
        if mol is not None:
            canon.add(canonical(s))
            heavy.append(mol.GetNumHeavyAtoms())
    return frozenset(canon), float(np.mean(heavy))
