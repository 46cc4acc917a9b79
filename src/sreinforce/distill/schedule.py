"""When to fit and when to sample from the formula, on any clock ``t``.

``t`` counts from 1 and is whatever the learner steps: an episode (S-REINFORCE), an iteration
(S-ReLeaSE) or an update (S-PPO). A fit made after step t is installed at the start of step
``t + every``, the next step that can sample from it, so a step samples from the formula only
once some fit is at least ``every`` steps old.
"""

from __future__ import annotations

from dataclasses import dataclass

from sreinforce.errors import UserError


@dataclass(frozen=True)
class Schedule:
    """Fits at ``t >= fit_start`` with ``t % every == 0`` (up to ``fit_stop``, or open-ended);
    formula-sampled steps at ``sample_start <= t <= sample_stop`` with ``t % every == 0`` once
    a formula exists (``sample_start=None``: never; ``sample_stop=None``: open-ended).

    Table 1 of the paper: ``Schedule(fit_start=400, every=10, sample_start=500,
    sample_stop=1800)`` over 2000 episodes has 161 fits and 131 formula-sampled episodes.
    """

    fit_start: int
    every: int
    fit_stop: int | None = None
    sample_start: int | None = None
    sample_stop: int | None = None

    def __post_init__(self) -> None:
        if self.every < 1 or self.fit_start < 1:
            raise UserError(f"a schedule needs every >= 1 and fit_start >= 1, got every="
                            f"{self.every}, fit_start={self.fit_start}")
        for start, stop, what in ((self.fit_start, self.fit_stop, "fit"),
                                  (self.sample_start, self.sample_stop, "sample")):
            if start is not None and stop is not None and stop < start:
                raise UserError(f"{what}_stop ({stop}) must be >= {what}_start ({start})")

    @property
    def first_fit(self) -> int | None:
        """The first step that fits, or None if the fit window holds no multiple of every."""
        t = -(-self.fit_start // self.every) * self.every
        return t if self.fit_stop is None or t <= self.fit_stop else None

    def fits_at(self, t: int) -> bool:
        """Whether the formulas are fitted after step ``t``."""
        return (t >= self.fit_start and t % self.every == 0
                and (self.fit_stop is None or t <= self.fit_stop))

    def in_formula_window(self, t: int) -> bool:
        """Whether step ``t`` samples from the formula if the learner has one (a formula set
        by hand counts too; :meth:`samples_from_formula_at` asks for one from these fits)."""
        return (self.sample_start is not None and self.sample_start <= t
                and t % self.every == 0 and (self.sample_stop is None or t <= self.sample_stop))

    def samples_from_formula_at(self, t: int) -> bool:
        """Whether step ``t`` samples from the formula: in the window, and a fit of this
        schedule is installed by then (at first_fit + every)."""
        first = self.first_fit
        return self.in_formula_window(t) and first is not None and t >= first + self.every

    def fits(self, until: int) -> list[int]:
        """The steps 1..until that fit."""
        return [t for t in range(1, until + 1) if self.fits_at(t)]

    def formula_samples(self, until: int) -> list[int]:
        """The steps 1..until that sample from the formula."""
        return [t for t in range(1, until + 1) if self.samples_from_formula_at(t)]
