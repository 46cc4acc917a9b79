"""S-ReLeaSE's symbolic policy: 45 formulas of the state, one per token, normalised by softmax.

Each formula f_k approximates log pi_theta(k | s) (the paper prints its formulas as log pi);
pi_sym(k | s) = softmax_k(f(s)). Formula outputs are clipped to [-LOGIT_CLIP, LOGIT_CLIP] and a
non-finite output counts as -LOGIT_CLIP, so the distribution is always proper. With ``bounds``
(the least and greatest log pi_theta(k | s) each formula was fitted on) f_k is clipped to its
range too: a formula then cannot make a token likelier than pi_theta ever made it on the fit's
states when it extrapolates to a state it never saw. The state is one of `state.DESIGNS`, built
as the molecule grows.
"""

from __future__ import annotations

import numpy as np

from sreinforce.chem.state import StateTracker, check_design, feature_names
from sreinforce.chem.vocab import END_ID, N_TOKENS, START_ID, TOKENS
from sreinforce.symbolic.expression import Expression

LOGIT_CLIP = 30.0


def log_softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=-1, keepdims=True)
    return z - np.log(np.exp(z).sum(axis=-1, keepdims=True))


class SymbolicTokenPolicy:
    """pi_sym over the 45 tokens from 45 `Expression`s of the state (design ``design``)."""

    def __init__(self, formulas: list[Expression], design: str = "fingerprint",
                 bounds: np.ndarray | None = None, grammar: bool = False) -> None:
        if len(formulas) != N_TOKENS:
            raise ValueError(f"need {N_TOKENS} formulas, got {len(formulas)}")
        self.design = check_design(design)
        n = len(feature_names(design))
        if any(f.n_features != n for f in formulas):
            raise ValueError(f"formulas must take the {n} features of the '{design}' state")
        self.formulas = formulas
        self.grammar = grammar
        """With ``grammar`` `sample` draws from pi_sym renormalised over the tokens
        `grammar.allowed_next` permits (the masked policy of `--grammar-mask`), and returns
        those masked log-probabilities."""
        self.bounds = None if bounds is None else np.asarray(bounds, dtype=np.float64)
        if self.bounds is not None and self.bounds.shape != (2, N_TOKENS):
            raise ValueError(f"bounds must have shape (2, {N_TOKENS})")

    def log_probs(self, states: np.ndarray, legal: np.ndarray | None = None) -> np.ndarray:
        """(n, 45) log pi_sym(k | s) for states (n, n_features); with ``legal`` (n, 45) the
        distribution renormalised over each row's legal tokens (-inf elsewhere)."""
        cols = []
        for f in self.formulas:
            v = np.broadcast_to(np.asarray(f.evaluate(states), dtype=np.float64),
                                (states.shape[0],))
            cols.append(np.where(np.isfinite(v), v, -LOGIT_CLIP))
        z = np.clip(np.stack(cols, axis=1), -LOGIT_CLIP, LOGIT_CLIP)
        if self.bounds is not None:
            z = np.clip(z, self.bounds[0], self.bounds[1])
        if legal is not None:
            z = np.where(legal, z, -np.inf)
        return log_softmax(z)

    def sample(self, n: int, max_length: int, rng: np.random.Generator
               ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """``n`` token sequences (``<`` .. ``>`` or cut at max_length) and per-token log pi_sym."""
        seqs = [[START_ID] for _ in range(n)]
        logps: list[list[float]] = [[] for _ in range(n)]
        trackers = [StateTracker(self.design) for _ in range(n)]
        alive = list(range(n))
        for _ in range(max_length + 1):
            if not alive:
                break
            lp = self.log_probs(np.stack([trackers[i].vector for i in alive]))
            if self.grammar:
                from sreinforce.chem.grammar import allowed_next

                ok = np.stack([allowed_next(trackers[i].grammar) for i in alive])
                lp = log_softmax(np.where(ok, lp, -np.inf))
            p = np.exp(lp)
            u = rng.random(len(alive))
            tokens = np.minimum((p.cumsum(axis=1) < u[:, None]).sum(axis=1), N_TOKENS - 1)
            still = []
            for row, i in enumerate(alive):
                tok = int(tokens[row])
                seqs[i].append(tok)
                logps[i].append(float(lp[row, tok]))
                if tok == END_ID:
                    continue
                still.append(i)
                trackers[i].push(TOKENS[tok])
            alive = still
        return [np.array(s) for s in seqs], [np.array(x) for x in logps]
