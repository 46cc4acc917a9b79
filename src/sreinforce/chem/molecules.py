"""RDKit helpers: sanitised parsing, Crippen logP, heavy atoms, 1024-bit Morgan fingerprints
(and a cache of the fingerprints of parsed prefixes, for `state`)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from sreinforce.chem._rdkit import Chem, Crippen, rdFingerprintGenerator

FP_BITS = 1024
FP_RADIUS = 2
_FPGEN = rdFingerprintGenerator.GetMorganGenerator(radius=FP_RADIUS, fpSize=FP_BITS)


def parse(smiles: str):
    """RDKit molecule after full sanitisation, or None (empty strings are invalid)."""
    if not smiles:
        return None
    return Chem.MolFromSmiles(smiles)


def is_valid(smiles: str) -> bool:
    return parse(smiles) is not None


def crippen_logp(smiles: str) -> float | None:
    mol = parse(smiles)
    return None if mol is None else float(Crippen.MolLogP(mol))


def heavy_atoms(smiles: str) -> int | None:
    mol = parse(smiles)
    return None if mol is None else mol.GetNumHeavyAtoms()


def canonical(smiles: str) -> str | None:
    mol = parse(smiles)
    return None if mol is None else Chem.MolToSmiles(mol)


class RandomSmiles:
    """Randomised SMILES (Arus-Pous et al. 2019): each call writes every molecule of ``smiles``
    anew from a random atom order, seeded from ``rng``, so the same rng gives the same strings.
    A string RDKit cannot parse, or whose rewrite leaves the 45-token alphabet or ``max_length``
    characters, is kept as given."""

    def __init__(self, smiles: list[str], max_length: int = 100) -> None:
        self.max_length = max_length
        self.mols = {s: parse(s) for s in dict.fromkeys(smiles)}

    def __call__(self, smiles: list[str], rng) -> list[str]:
        from sreinforce.chem.vocab import in_alphabet

        out = []
        for s in smiles:
            seed = rng.randrange(2**31)
            mol = self.mols.get(s) if s in self.mols else parse(s)
            r = s if mol is None else Chem.MolToRandomSmilesVect(mol, 1, randomSeed=seed)[0]
            out.append(r if in_alphabet(r) and len(r) <= self.max_length else s)
        return out


def bit_fingerprint(smiles: str):
    """The same fingerprint as an RDKit bit vector (for DataStructs' Tanimoto), or None."""
    mol = parse(smiles)
    return None if mol is None else _FPGEN.GetFingerprint(mol)


def fingerprint_of(mol) -> np.ndarray:
    """1024-bit Morgan fingerprint (radius 2) of an RDKit molecule as float64 0/1."""
    return _FPGEN.GetFingerprintAsNumPy(mol).astype(np.float64)


@lru_cache(maxsize=200_000)
def _prefix_fp(prefix: str) -> bytes | None:
    mol = parse(prefix)
    return None if mol is None else np.packbits(fingerprint_of(mol).astype(np.uint8)).tobytes()


@lru_cache(maxsize=200_000)
def _prefix_parses(prefix: str) -> bool:
    """Whether RDKit parses and sanitises ``prefix`` (`_prefix_fp` is not None), without the
    fingerprint: the ``grammar`` state design needs no more."""
    return parse(prefix) is not None
