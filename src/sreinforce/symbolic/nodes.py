"""The nodes of a formula tree: constants, input columns and primitive calls."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Const:
    """A numeric constant (float64)."""

    value: float


@dataclass(frozen=True)
class Var:
    """Input column ``index`` of X."""

    index: int


@dataclass(frozen=True)
class Call:
    """A primitive from `FUNCTIONS` applied to its arguments."""

    op: str
    args: tuple[Node, ...]


Node = Const | Var | Call
