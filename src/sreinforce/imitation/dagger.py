"""DAgger (Ross, Gordon, Bagnell 2011) with a formula student and selection by return.

Round 0 fits one symbolic regression per output on states of teacher rollouts labelled by the
teacher. Each later round rolls out the current formula (with probability ``beta_r`` per step the
teacher acts instead; beta_r = beta^r), labels the visited states with the teacher, adds them to
the data set, refits every output warm-started from its previous Pareto front, and picks the
formulas by return (`select.select_by_return`). The round kept is the one whose formulas score
the highest mean return on the validation seeds.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sreinforce.algorithms.rollout import rollout
from sreinforce.imitation.select import MakePolicy, folded, returns, select_by_return
from sreinforce.imitation.teachers import Teacher
from sreinforce.symbolic.expression import Expression
from sreinforce.symbolic.regressor import SymbolicRegressor

TRAIN_SEED_BASE = 30_000
"""Env seeds of the rollouts whose states are labelled: round r, episode i -> 30000+1000r+i."""
SELECT_SEED_BASE = 40_000
"""Env seeds of the episodes that score Pareto candidates."""
VAL_SEED_BASE = 50_000
"""Env seeds of the episodes that pick the best round (and check tuned constants)."""


@dataclass
class Dataset:
    """The aggregated states and the teacher's targets for them (one row per state)."""

    X: np.ndarray
    Y: np.ndarray
    rounds: list[int] = field(default_factory=list)
    """Round that added each row."""

    def add(self, X: np.ndarray, Y: np.ndarray, round_: int) -> None:
        self.X = np.concatenate([self.X, X]) if len(self.X) else X
        self.Y = np.concatenate([self.Y, Y]) if len(self.Y) else Y
        self.rounds += [round_] * len(X)


class TeacherMix:
    """Rollout policy: the teacher acts with probability beta at each step, else the formula."""

    def __init__(self, formula: Any, teacher: Teacher, beta: float) -> None:
        self.formula, self.teacher, self.beta = formula, teacher, beta

    def sample(self, obs: np.ndarray, rng: np.random.Generator) -> tuple[Any, float]:
        who = self.teacher if self.beta > 0 and rng.random() < self.beta else self.formula
        return who.greedy(obs), 0.0

    def greedy(self, obs: np.ndarray) -> Any:
        return self.formula.greedy(obs)


def collect(env: Any, policy: Any, seeds: list[int], rng_seed: int) -> np.ndarray:
    """The states visited by ``policy`` on the env seeds ``seeds`` (float64, stacked)."""
    states = [rollout(env, policy, s, np.random.default_rng([rng_seed, s]),
                      where=f"a distillation rollout (env seed {s})").obs for s in seeds]
    return np.concatenate(states).astype(np.float64)


def run_dagger(teacher: Teacher, env: Any, make_policy: MakePolicy, names: list[str],
               columns: Callable[[np.ndarray], np.ndarray], cfg: Any,
               log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """The DAgger loop; returns the best round's formulas, the data set and the history.

    ``columns(X)`` is the teacher's target per output for states X, shape (n, len(names)).
    ``cfg`` is an `api.DistillConfig`.
    """
    rng = np.random.default_rng([cfg.seed, 11])
    data = Dataset(np.empty((0, env.observation_space.shape[0])), np.empty((0, len(names))))
    select_seeds = [SELECT_SEED_BASE + i for i in range(cfg.select_episodes)]
    val_seeds = [VAL_SEED_BASE + i for i in range(cfg.val_episodes)]
    history: list[dict[str, Any]] = []
    warm: list[list[Expression] | None] = [None] * len(names)
    current: list[Expression] | None = None
    best: dict[str, Any] | None = None
    for r in range(cfg.rounds + 1):
        t0 = time.perf_counter()
        seeds = [TRAIN_SEED_BASE + 1000 * r + i for i in range(cfg.episodes)]
        beta = cfg.beta ** r if r > 0 else 1.0
        driver = teacher if r == 0 else TeacherMix(make_policy(current), teacher, beta)
        X = collect(env, driver, seeds, cfg.seed)
        data.add(X, columns(X), r)
        t1 = time.perf_counter()
        rows = np.arange(len(data.X))
        if len(rows) > cfg.max_rows:
            rows = np.sort(rng.choice(len(rows), cfg.max_rows, replace=False))
        fronts, fitted = [], []
        for k in range(len(names)):
            reg = SymbolicRegressor(
                backend="operon", population_size=cfg.population, generations=cfg.generations,
                max_length=cfg.max_length, function_set=tuple(cfg.functions),
                parsimony_coefficient=cfg.parsimony,
                random_state=int(np.random.SeedSequence([cfg.seed, r, k, 13])
                                 .generate_state(1)[0] >> 1),
                warm_start_programs=warm[k])
            reg.fit(data.X[rows], data.Y[rows, k])
            fronts.append(reg.pareto_)
            fitted.append(folded(reg.expression_))
            warm[k] = [e for e, _ in reg.pareto_]
        t2 = time.perf_counter()
        chosen, table = select_by_return(fronts, fitted, names, make_policy, env, select_seeds,
                                         cfg.candidates, cfg.tolerance, cfg.max_nodes)
        val = returns(env, make_policy(chosen), val_seeds)
        t3 = time.perf_counter()
        entry = {"round": r, "beta": beta if r > 0 else None, "rows": int(len(data.X)),
                 "rows_added": int(len(X)), "validation_return": float(val.mean()),
                 "validation_std": float(val.std()),
                 "formulas": [str(e) for e in chosen],
                 "trees": [e.to_json() for e in chosen],
                 "nodes": [e.complexity for e in chosen], "table": table,
                 "seconds": {"rollouts": t1 - t0, "fit": t2 - t1, "select": t3 - t2}}
        history.append(entry)
        log(f"round {r}: {len(data.X)} states, validation return {val.mean():.1f}, "
            f"nodes {entry['nodes']}, {t3 - t0:.0f}s")
        if best is None or val.mean() > best["validation_return"]:
            best = {"round": r, "validation_return": float(val.mean()), "exprs": chosen}
        current = chosen
    return {"exprs": best["exprs"], "best_round": best["round"],
            "validation_return": best["validation_return"], "history": history,
            "data": data, "val_seeds": val_seeds}
