"""sreinforce: S-REINFORCE, a neural policy distilled into readable formulas during training.

``from sreinforce import SReinforce, Reinforce, SymbolicPolicy, EvalCallback, make_env``; the
names load on first use, so ``SymbolicPolicy`` (numpy only) never imports torch.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"
__all__ = ["EvalCallback", "Reinforce", "SReinforce", "SymbolicPolicy", "make_env",
           "__version__"]

_LAZY = {"EvalCallback": "sreinforce.algorithms.callbacks",
         "Reinforce": "sreinforce.algorithms.reinforce",
         "SReinforce": "sreinforce.algorithms.s_reinforce",
         "SymbolicPolicy": "sreinforce.policies.symbolic",
         "make_env": "sreinforce.envs"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'sreinforce' has no attribute {name!r}")
