"""Lazy RDKit import: one actionable line when the chem extra is missing; logging silenced."""

from __future__ import annotations

from sreinforce.errors import UserError

try:
    import rdkit
    from rdkit import Chem, DataStructs, RDLogger
    from rdkit.Chem import Crippen, rdFingerprintGenerator
except ImportError:  # pragma: no cover - depends on the environment
    raise UserError("install the chem extra: pip install sreinforce[chem]") from None

RDLogger.DisableLog("rdApp.*")

__all__ = ["rdkit", "Chem", "Crippen", "DataStructs", "rdFingerprintGenerator"]
