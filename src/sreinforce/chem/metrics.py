"""Benchmark-grade metrics of a set of generated SMILES, with MOSES's definitions.

MOSES (Polykovskiy et al. 2020, `moses/metrics/metrics.py`, `get_all_metrics`): validity is the
share of all samples RDKit parses and sanitises; the other metrics run on the valid molecules,
canonical SMILES, duplicates kept. unique@k = distinct / k over the first k valid molecules
(fewer when fewer are valid, as MOSES, which warns); novelty = distinct valid molecules absent
from the training set / distinct valid; IntDiv1 = 1 - mean Tanimoto over all ordered pairs of
valid molecules, self-pairs included, on 1024-bit Morgan radius-2 fingerprints. Not from
MOSES: scaffold_share = distinct Bemis-Murcko scaffolds / valid molecules (acyclic molecules
share the empty scaffold), FCD to our corpus (the `fcd` package's ChemNet; not comparable with
MOSES's FCD/Test, whose reference is the MOSES test set), SA score (Ertl & Schuffenhauer 2009,
RDKit Contrib) and QED (RDKit) distributions.
"""

from __future__ import annotations

import hashlib
import os
import sys
from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path

import numpy as np

from sreinforce.chem._rdkit import Chem
from sreinforce.chem.molecules import fingerprint_of, parse
from sreinforce.chem.vocab import in_alphabet

UNIQUE_AT = (1000, 10000)
DATA = Path(__file__).parent / "data"


def valid_canonical(smiles: Iterable[str]) -> list[str]:
    """Canonical SMILES of the valid molecules, in order, duplicates kept."""
    out = []
    for s in smiles:
        mol = parse(s) if in_alphabet(s) else None
        if mol is not None:
            out.append(Chem.MolToSmiles(mol))
    return out


def unique_at(valid: list[str], k: int) -> float:
    """unique@k: distinct / number over the first k valid molecules (MOSES)."""
    head = valid[:k]
    return len(set(head)) / len(head) if head else 0.0


def internal_diversity(valid: list[str], chunk: int = 2000) -> float:
    """IntDiv1 = 1 - mean over all ordered pairs (self-pairs included) of the Tanimoto
    similarity of 1024-bit Morgan radius-2 fingerprints (MOSES's definition)."""
    return _internal_diversity([parse(s) for s in valid], chunk)


def _internal_diversity(mols: list, chunk: int = 2000) -> float:
    if not mols:
        return 0.0
    fps = np.stack([fingerprint_of(m) for m in mols]).astype(np.float32)
    counts = fps.sum(axis=1)
    total = 0.0
    for i in range(0, len(fps), chunk):
        inter = fps[i:i + chunk] @ fps.T
        union = counts[i:i + chunk, None] + counts[None, :] - inter
        sim = np.divide(inter, union, out=np.ones_like(inter), where=union > 0)
        total += float(sim.sum(dtype=np.float64))
    return 1.0 - total / len(fps) ** 2


def scaffold(smiles: str) -> str:
    """Bemis-Murcko scaffold (canonical SMILES; '' for an acyclic molecule)."""
    return _scaffold(parse(smiles))


def _scaffold(mol) -> str:
    from rdkit.Chem.Scaffolds import MurckoScaffold

    return MurckoScaffold.MurckoScaffoldSmiles(mol=mol)


def scaffold_share(valid: list[str]) -> float:
    """Distinct Bemis-Murcko scaffolds / valid molecules."""
    return _scaffold_share([parse(s) for s in valid])


def _scaffold_share(mols: list) -> float:
    return len({_scaffold(m) for m in mols}) / len(mols) if mols else 0.0


@lru_cache(maxsize=1)
def _sascorer():
    from rdkit.Chem import RDConfig

    path = os.path.join(RDConfig.RDContribDir, "SA_Score")
    if path not in sys.path:
        sys.path.append(path)
    import sascorer

    return sascorer


def sa_scores(valid: list[str]) -> np.ndarray:
    """Synthetic accessibility, 1 (easy) .. 10 (hard)."""
    return _sa_scores([parse(s) for s in valid])


def _sa_scores(mols: list) -> np.ndarray:
    sa = _sascorer()
    return np.array([sa.calculateScore(m) for m in mols])


def qed_scores(valid: list[str]) -> np.ndarray:
    return _qed_scores([parse(s) for s in valid])


def _qed_scores(mols: list) -> np.ndarray:
    from rdkit.Chem import QED

    return np.array([QED.qed(m) for m in mols])


@lru_cache(maxsize=1)
def _chemnet():
    import torch
    from fcd import load_ref_model

    model = load_ref_model()
    return model.to(torch.device("cpu"))


def chemnet_stats(smiles: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance of ChemNet's penultimate activations over ``smiles``."""
    from fcd import get_predictions

    act = get_predictions(_chemnet(), list(smiles), device="cpu").astype(np.float64)
    return act.mean(axis=0), np.cov(act.T)


def smiles_digest(smiles: tuple[str, ...]) -> str:
    return hashlib.sha256("\n".join(smiles).encode()).hexdigest()


@lru_cache(maxsize=2)
def reference_stats(reference: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """ChemNet statistics of a reference set: read from the shipped
    ``data/chemnet-corpus.npz`` when it was computed on exactly ``reference`` (the embedded
    corpus; ~2 CPU minutes saved per run), computed otherwise."""
    path = DATA / "chemnet-corpus.npz"
    if path.is_file():
        with np.load(path) as f:
            if str(f["digest"]) == smiles_digest(reference):
                return f["mu"].astype(np.float64), f["sigma"].astype(np.float64)
    return chemnet_stats(reference)


def write_reference_stats(reference: tuple[str, ...], path: Path) -> None:
    mu, sigma = chemnet_stats(reference)
    np.savez_compressed(path, mu=mu.astype(np.float32), sigma=sigma.astype(np.float32),
                        digest=smiles_digest(reference))


def fcd(valid: list[str], reference: tuple[str, ...]) -> float | None:
    """Frechet ChemNet distance between ``valid`` and ``reference`` (canonical SMILES); None
    with fewer than 2 molecules on a side, or without the `fcd` package."""
    try:
        from fcd import calculate_frechet_distance
    except ImportError:
        return None
    if len(valid) < 2 or len(reference) < 2:
        return None
    mu1, s1 = chemnet_stats(tuple(valid))
    mu2, s2 = reference_stats(reference)
    return float(calculate_frechet_distance(mu1=mu1, sigma1=s1, mu2=mu2, sigma2=s2))


def _distribution(values: np.ndarray, name: str) -> dict[str, float | None]:
    if not len(values):
        return {f"{name}_mean": None, f"{name}_std": None, f"{name}_median": None}
    return {f"{name}_mean": float(values.mean()), f"{name}_std": float(values.std()),
            f"{name}_median": float(np.median(values))}


def benchmark(smiles: list[str], corpus_canonical: frozenset[str],
              corpus_reference: tuple[str, ...] | None = None, fcd_n: int = 2000
              ) -> dict[str, float | None]:
    """All metrics of the samples ``smiles`` (module docstring); ``corpus_reference``:
    canonical corpus SMILES for the FCD, computed on the first ``fcd_n`` valid molecules
    (ChemNet costs ~5-9 CPU ms a molecule; None: no FCD)."""
    valid = valid_canonical(smiles)
    mols = [parse(s) for s in valid]  # parsed once for the fingerprint, scaffold, SA and QED
    out: dict[str, float | None] = {
        "n": len(smiles), "n_valid": len(valid),
        "validity": len(valid) / len(smiles) if smiles else 0.0}
    for k in UNIQUE_AT:
        out[f"unique_{k // 1000}k"] = unique_at(valid, k)
    distinct = set(valid)
    out["novelty"] = len(distinct - corpus_canonical) / len(distinct) if distinct else 0.0
    out["intdiv"] = _internal_diversity(mols)
    out["scaffold_share"] = _scaffold_share(mols)
    out["fcd"] = fcd(valid[:fcd_n], corpus_reference) if corpus_reference else None
    out["fcd_n"] = min(fcd_n, len(valid)) if corpus_reference else 0
    out.update(_distribution(_sa_scores(mols), "sa"))
    out.update(_distribution(_qed_scores(mols), "qed"))
    return out
