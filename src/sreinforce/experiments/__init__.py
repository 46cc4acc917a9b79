"""Many runs: seeds x presets x algos on local processes or Ray, and the report over them.

``run_experiment`` (run.py) plans and executes the runs, ``build_report`` (report.py) reads the
run directories back into report.json, report.md and one figure per preset.
"""

from __future__ import annotations

from sreinforce.experiments.report import build_report
from sreinforce.experiments.run import run_experiment

__all__ = ["build_report", "run_experiment"]
