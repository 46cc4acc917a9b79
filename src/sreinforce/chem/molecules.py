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


def fingerprint_of(mol) -> np.ndarray:
    """1024-bit Morgan fingerprint (radius 2) of an RDKit molecule as float64 0/1."""
    return _FPGEN.GetFingerprintAsNumPy(mol).astype(np.float64)


@lru_cache(maxsize=200_000)
def _prefix_fp(prefix: str) -> bytes | None:
    mol = parse(prefix)
    return None if mol is None else np.packbits(fingerprint_of(mol).astype(np.uint8)).tobytes()
