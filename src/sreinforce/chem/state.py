"""The state S-ReLeaSE's formulas see before each token of a partial SMILES (docs/chem.md).

Three designs:
- ``fingerprint``: the 1024-bit Morgan fingerprint (radius 2) of the longest prefix RDKit
  parses, zeros while none does (the first design);
- ``grammar``: `grammar.FEATURES` (ring labels open, branch depth, valence left, last token..);
- ``grammar+fingerprint``: both, grammar first.
"""

from __future__ import annotations

import numpy as np

from sreinforce.chem.grammar import FEATURES, GrammarTracker
from sreinforce.chem.molecules import FP_BITS, _prefix_fp, _prefix_parses

DESIGNS = ("fingerprint", "grammar", "grammar+fingerprint")


def feature_names(design: str) -> list[str]:
    """Variable names of the formulas under ``design``."""
    fp = [f"s{i}" for i in range(FP_BITS)]
    return {"fingerprint": fp, "grammar": list(FEATURES),
            "grammar+fingerprint": list(FEATURES) + fp}[check_design(design)]


def check_design(design: str) -> str:
    if design not in DESIGNS:
        raise ValueError(f"state design must be one of {', '.join(DESIGNS)}, got '{design}'")
    return design


class StateTracker:
    """The state of one growing SMILES: ``push`` a character, read ``vector``."""

    def __init__(self, design: str) -> None:
        self.design = check_design(design)
        self.grammar = GrammarTracker()
        self.fp = np.zeros(FP_BITS)
        self.parses = False
        self._vector = self._build()

    def push(self, ch: str) -> None:
        self.grammar.push(ch)
        if self.design == "grammar":  # whether it parses, without the fingerprint
            self.parses = _prefix_parses(self.grammar.prefix)
        else:
            packed = _prefix_fp(self.grammar.prefix)
            self.parses = packed is not None
            if self.parses:
                self.fp = np.unpackbits(np.frombuffer(packed, dtype=np.uint8)
                                        ).astype(np.float64)
        self._vector = self._build()

    def _build(self) -> np.ndarray:
        if self.design == "fingerprint":
            return self.fp
        g = self.grammar.features(self.parses)
        return g if self.design == "grammar" else np.concatenate((g, self.fp))

    @property
    def vector(self) -> np.ndarray:
        return self._vector


def prefix_states(smiles: str, design: str = "fingerprint") -> np.ndarray:
    """The state before each token of ``<`` + smiles + ``>``: (len(smiles) + 1, n_features).

    State t is the state after reading smiles[:t] (t = 0 is the empty start state).
    """
    tracker = StateTracker(design)
    rows = [tracker.vector]
    for ch in smiles:
        tracker.push(ch)
        rows.append(tracker.vector)
    return np.stack(rows)
