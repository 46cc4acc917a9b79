"""Symbolic regression: fitted formulas (`Expression`) and the engines that find them.

`Expression` and `FUNCTIONS` need numpy only. `SymbolicRegressor` and `fit_many` (which bring
in scikit-learn, and the engines when fitting) are loaded on first use, so
``import sreinforce.symbolic.expression`` stays light.
"""

from __future__ import annotations

from typing import Any

from sreinforce.symbolic.expression import Expression
from sreinforce.symbolic.functions import FUNCTIONS

__all__ = ["FUNCTIONS", "Expression", "SymbolicRegressor", "fit_many"]


def __getattr__(name: str) -> Any:
    if name == "SymbolicRegressor":
        from sreinforce.symbolic.regressor import SymbolicRegressor

        return SymbolicRegressor
    if name == "fit_many":
        from sreinforce.symbolic.multi import fit_many

        return fit_many
    raise AttributeError(f"module 'sreinforce.symbolic' has no attribute {name!r}")
