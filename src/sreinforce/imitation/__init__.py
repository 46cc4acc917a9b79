"""Distil any trained agent into formulas that control: teachers, DAgger, selection by return,
CMA-ES constants (docs/distill.md)."""

from sreinforce.imitation.api import DistillConfig, distill_teacher, equation_table, final_distill
from sreinforce.imitation.teachers import Teacher, load_teacher

__all__ = ["DistillConfig", "Teacher", "distill_teacher", "equation_table", "final_distill",
           "load_teacher"]
