"""The generator and predictor weights shipped in ``sreinforce/chem/data``."""

from __future__ import annotations

from pathlib import Path

from sreinforce.chem import generator as _generator
from sreinforce.chem import predictor as _predictor
from sreinforce.errors import UserError

DATA = Path(__file__).parent / "data"


def generator_path(path: str | Path | None = None) -> Path:
    return Path(path) if path else DATA / "generator.pt"


def predictor_path(labels: str = "crippen", path: str | Path | None = None) -> Path:
    return Path(path) if path else DATA / f"predictor-{labels}.pt"


def generator(path: str | Path | None = None):
    """(StackGRU, meta) from ``path`` or the shipped ``generator.pt``."""
    p = generator_path(path)
    if not p.is_file():
        raise UserError(f"generator weights not found: {p} (run 'sreinforce chem pretrain')")
    return _generator.load(p)


def predictor(labels: str = "crippen", path: str | Path | None = None):
    """(LogPPredictor, meta) trained on 'crippen' or 'experimental' labels."""
    p = predictor_path(labels, path)
    if not p.is_file():
        raise UserError(f"predictor weights not found: {p} (run 'sreinforce chem pretrain')")
    return _predictor.load(p)
