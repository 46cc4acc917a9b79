"""RDKit helpers: sanitised parsing, Crippen logP, heavy atoms, 1024-bit Morgan fingerprints."""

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


def prefix_states(smiles: str) -> np.ndarray:
    """The state before each token of ``<`` + smiles + ``>``: (len(smiles) + 1, 1024).

    State t (before token t is chosen, t = 0..len(smiles)) is the Morgan fingerprint of the
    longest prefix smiles[:k], k <= t, that RDKit parses; all zeros while no prefix parses
    (the empty start state included). Parsed prefixes are cached across calls.
    """
    states = np.zeros((len(smiles) + 1, FP_BITS), dtype=np.float64)
    current = np.zeros(FP_BITS, dtype=np.float64)
    for t in range(len(smiles) + 1):
        if t > 0:
            packed = _prefix_fp(smiles[:t])
            if packed is not None:
                current = np.unpackbits(np.frombuffer(packed, dtype=np.uint8)).astype(np.float64)
        states[t] = current
    return states
