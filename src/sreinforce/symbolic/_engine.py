"""The backend protocol: what one SR engine file supplies, and what a fit hands back.

A backend is one module (``_operon.py``, ``_gplearn.py``) that ends with ``BACKEND =
Backend(...)``; `backends.BACKENDS` registers it by name. The regressor never names an engine:
adding one is a new file and one line in the registry.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sreinforce.symbolic.nodes import Node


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


@dataclass(frozen=True)
class Backend:
    """One symbolic-regression engine behind `SymbolicRegressor`."""

    name: str
    supported: frozenset[str]
    """Our primitives (`FUNCTIONS` names) the engine can search with."""
    fit: Callable[[np.ndarray, np.ndarray, dict[str, Any], int, list[Node]], EngineResult]
    """``fit(X, y, params, seed, warm_roots)``: one seeded run; engines are imported inside."""
    linear_scaling: bool
    """Candidates come before a least-squares ``a + b * f`` the regressor folds in, and warm
    starts are handed over without it (operon)."""
    trust_best: bool
    """Without warm starts the engine's own ``best`` is the pick (gplearn); otherwise the
    regressor picks from the Pareto front by R2 and parsimony."""
    optimizer: bool
    """Supports ``optimizer_iterations > 0`` (local constant optimisation)."""
