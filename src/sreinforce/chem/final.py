"""S-ReLeaSE's final formulas: refits on the fine-tuned generator, selected by validity.

The online fits (every ``sr_every`` iterations, 50 GP generations) drive the IS steps; how well
their last set generates molecules alone varies a lot between seeds (docs/chem.md: one GP run
per token, 6-67% valid). With ``final_fits`` K > 0, after fine-tuning: ``sr_molecules`` valid
molecules are sampled from the fine-tuned generator (torch seed ``[seed, 17]``), their states
labelled with log pi_theta, and the 45 token formulas fitted K times (SR seeds differ, the
online settings with ``final_fit_generations`` GP generations). Each candidate set samples
``FINAL_VAL_N`` molecules alone (rng ``[seed, 18]``) and the set with the most valid ones is
kept: selection by what the formulas generate, as `imitation` selects control formulas by
return. The kept set is written to ``final_formulas.json``; its own formula-only sample
(``formula_n`` molecules, rng ``[seed, 19]``, disjoint from the selection's) is
``final_formula_only`` in summary.json, beside the online set's ``formula_only``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.generator import StackGRU
from sreinforce.chem.molecules import is_valid
from sreinforce.chem.symbolic_policy import SymbolicTokenPolicy
from sreinforce.chem.train import (finished_smiles, label_states, nn_sample, sr_data,
                                   target_bounds)
from sreinforce.distill import column, fit_one, sr_seed
from sreinforce.symbolic.expression import Expression

FINAL_VAL_N = 300
"""Molecules each candidate formula set samples for the selection."""
_SEED_OFFSET = 1000
"""Fit index of candidate c in `sr_seed` (online fits use their iteration, < 1000)."""
_ROUND_OFFSET = 100
"""DAgger round r of candidate c is fit index 1000 + c + 100 r (c < 100)."""


def _validity(policy: SymbolicTokenPolicy, n: int, max_length: int,
              rng: np.random.Generator) -> tuple[float, list[str]]:
    seqs, _ = policy.sample(n, max_length, rng)
    smiles = [finished_smiles(s) for s in seqs]
    return sum(map(is_valid, smiles)) / len(smiles), smiles


def _fit(X: np.ndarray, Y: np.ndarray, cfg: ReleaseConfig, c: int, r: int
         ) -> SymbolicTokenPolicy:
    """The 45 token formulas of candidate ``c``, DAgger round ``r``, fitted on (X, Y)."""
    fits = [fit_one({"params": cfg.sr_params(),
                     "seed": sr_seed(cfg.seed, _SEED_OFFSET + c + _ROUND_OFFSET * r, k),
                     "X": Xk, "y": yk, "warm": None})
            for k, (Xk, yk) in ((k, column(X, Y, k)) for k in range(Y.shape[1]))]
    bounds = target_bounds(Y) if cfg.sr_bounds else None
    return SymbolicTokenPolicy([Expression.from_json(f["expression"]) for f in fits],
                               cfg.state, bounds, grammar=cfg.grammar_mask)


def final_fits(model: StackGRU, config: ReleaseConfig,
               log: Callable[[str], None] = lambda s: None
               ) -> tuple[SymbolicTokenPolicy, list[str], dict[str, Any]]:
    """(the kept formula policy, its ``formula_n`` formula-only SMILES, the record)."""
    t0 = time.perf_counter()
    cfg = dataclasses.replace(config, sr_generations=config.final_fit_generations)
    gen = torch.Generator().manual_seed(int(np.random.SeedSequence([config.seed, 17])
                                            .generate_state(1)[0]))
    valid: list[np.ndarray] = []
    draws = 0
    want = config.final_fit_molecules
    while len(valid) < want and draws < max(100, 2 * -(-want // 50)):
        seqs, _ = nn_sample(model, 50, gen)
        valid += [s for s in seqs if is_valid(finished_smiles(s))]
        draws += 1
    n = min(len(valid), want)
    if n == 0:
        raise RuntimeError("the fine-tuned generator sampled no valid molecule in 5,000 tries")
    X0, Y0, info = sr_data(model, valid[:n], np.ones(n), cfg)
    max_length = model.config.max_length
    candidates = []
    for c in range(config.final_fits):
        X, Y = X0, Y0
        policy = _fit(X, Y, cfg, c, 0)
        for r in range(1, config.final_dagger + 1):
            seqs, _ = policy.sample(config.final_dagger_molecules, max_length,
                                    np.random.default_rng([config.seed, 20, c, r]))
            Xd, Yd, _ = label_states(model, seqs, cfg)
            X, Y = np.concatenate([X, Xd]), np.concatenate([Y, Yd])
            policy = _fit(X, Y, cfg, c, r)
        v, _ = _validity(policy, FINAL_VAL_N, max_length, np.random.default_rng([config.seed,
                                                                                18, c]))
        candidates.append((v, policy, len(X)))
        log(f"final fit {c + 1} of {config.final_fits}: {v:.1%} of {FINAL_VAL_N} formula-only "
            f"molecules valid ({len(X)} states)")
    best = max(range(len(candidates)), key=lambda i: candidates[i][0])
    policy = candidates[best][1]
    _, smiles = _validity(policy, config.formula_n, max_length,
                          np.random.default_rng([config.seed, 19]))
    record = {"fits": config.final_fits, "generations": config.final_fit_generations,
              "molecules": n, "rows": info["rows"], "dagger": config.final_dagger,
              "dagger_molecules": config.final_dagger_molecules,
              "candidates_rows": [rows for _, _, rows in candidates],
              "candidates_validity": [v for v, _, _ in candidates], "kept": best,
              "seconds": time.perf_counter() - t0}
    return policy, smiles, record
