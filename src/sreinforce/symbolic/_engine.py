"""What a backend fit hands back to the regressor."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sreinforce.symbolic.expression import Node


@dataclass
class EngineResult:
    """The engine's own pick, a few candidates per program length, and its bookkeeping."""

    best: Node
    """The engine's chosen model, already in its final form (operon: scale/offset folded in)."""
    candidates: list[Node]
    """The best program of each length in the final population (operon: before linear scaling)."""
    engine: Any
    evaluations: int
    generations: int
