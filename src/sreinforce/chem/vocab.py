"""The ReLeaSE 45-token character alphabet, encoding and the embedded SMILES corpus."""

from __future__ import annotations

import csv
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from sreinforce.errors import UserError

START, END, NEWLINE = "<", ">", "\n"
#: ReLeaSE's alphabet, one character per token: start, end, newline, digits, symbols, letters.
TOKENS: tuple[str, ...] = (
    (START, END, NEWLINE)
    + tuple("0123456789")
    + tuple("#%()+-/.=@[]\\")
    + tuple("ABCFHINOPSceilnoprs")
)
INDEX: dict[str, int] = {t: i for i, t in enumerate(TOKENS)}
N_TOKENS = len(TOKENS)
START_ID, END_ID = INDEX[START], INDEX[END]


def check_smiles(smiles: str) -> None:
    """Raise UserError naming the characters of ``smiles`` outside the alphabet."""
    bad = sorted({c for c in smiles if c not in INDEX or c in (START, END, NEWLINE)})
    if bad:
        raise UserError(f"SMILES {smiles!r} has character(s) {''.join(bad)!r} outside the "
                        f"45-token ReLeaSE alphabet")


def in_alphabet(smiles: str) -> bool:
    return bool(smiles) and all(c in INDEX and c not in (START, END, NEWLINE) for c in smiles)


def encode(smiles: str) -> list[int]:
    """``<`` + SMILES + ``>`` as token ids."""
    check_smiles(smiles)
    return [START_ID] + [INDEX[c] for c in smiles] + [END_ID]


def decode(ids: Iterable[int]) -> str:
    """Token ids back to a SMILES: drops a leading ``<`` and stops at the first ``>``."""
    out = []
    for i in ids:
        t = TOKENS[int(i)]
        if t == END:
            break
        if t == START and not out:
            continue
        out.append(t)
    return "".join(out)


def finished_smiles(seq: np.ndarray) -> str:
    """The SMILES of a sampled sequence, or '' when it never reached ``>``."""
    return decode(seq) if END_ID in seq[1:] else ""


def pad_batch(smiles: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Encoded SMILES padded with ``>`` into (B, T) int64 ids and a (B, T) bool mask."""
    return pad_ids([encode(s) for s in smiles])


def pad_ids(seqs: list) -> tuple[np.ndarray, np.ndarray]:
    """Token-id sequences padded with ``>`` into (B, T) int64 ids and a (B, T) bool mask."""
    T = max(len(s) for s in seqs)
    ids = np.full((len(seqs), T), END_ID, dtype=np.int64)
    mask = np.zeros((len(seqs), T), dtype=bool)
    for i, s in enumerate(seqs):
        ids[i, : len(s)] = s
        mask[i, : len(s)] = True
    return ids, mask


def rdkit_data_dir() -> Path:
    from sreinforce.chem._rdkit import rdkit

    return Path(rdkit.__file__).parent / "Data"


def embedded_corpus_files() -> list[Path]:
    d = rdkit_data_dir()
    return [d / "Pains" / "test_data" / "wehi_mols.csv", d / "NCI" / "first_5K.smi"]


def read_smiles_file(path: Path) -> list[str]:
    """First column of a CSV/TSV/SMI file (quotes stripped); a header row 'smiles' is skipped."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"corpus file not found: {path}")
    out = []
    with open(path, newline="") as f:
        sample = f.read(4096)
        f.seek(0)
        delim = "," if path.suffix == ".csv" or ("," in sample and "\t" not in sample) else None
        rows = csv.reader(f) if delim == "," else (line.split() for line in f)
        for row in rows:
            if not row or not row[0].strip():
                continue
            s = row[0].strip().strip('"')
            if s.lower() in ("smiles", "smi"):
                continue
            out.append(s)
    return out


def load_corpus(path: Path | None = None, max_length: int = 100) -> list[str]:
    """SMILES of ``path`` (default: rdkit's embedded sets) that fit the alphabet and length.

    Duplicates are dropped, order kept. ``max_length`` counts characters without ``<``/``>``.
    """
    files = embedded_corpus_files() if path is None else [Path(path)]
    seen: dict[str, None] = {}
    for f in files:
        for s in read_smiles_file(f):
            if in_alphabet(s) and len(s) <= max_length:
                seen.setdefault(s, None)
    if not seen:
        raise UserError(f"no SMILES in {', '.join(map(str, files))} fit the alphabet and "
                        f"max length {max_length}")
    return list(seen)


def read_experimental_labels(path: Path | None = None) -> list[tuple[str, float]]:
    """(SMILES, experimental logP) from the shipped ReLeaSE set (MIT, see data/README.md)."""
    path = Path(path) if path else Path(__file__).parent / "data" / "logP_labels.csv"
    with open(path, newline="") as f:
        return [(row["SMILES"], float(row["Kow"])) for row in csv.DictReader(f)]
