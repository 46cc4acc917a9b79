"""The registry of symbolic-regression backends: the one place that names them."""

from __future__ import annotations

from sreinforce.symbolic import _gplearn, _operon
from sreinforce.symbolic._engine import Backend

BACKENDS: dict[str, Backend] = {b.name: b for b in (_operon.BACKEND, _gplearn.BACKEND)}
"""Every backend by name; the first is the default."""
