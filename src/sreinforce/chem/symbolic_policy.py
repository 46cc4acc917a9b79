"""S-ReLeaSE's symbolic policy: 45 formulas of the state, one per token, normalised by softmax.

Each formula f_k approximates log pi_theta(k | s) (the paper prints its formulas as log pi);
pi_sym(k | s) = softmax_k(f(s)). Formula outputs are clipped to [-LOGIT_CLIP, LOGIT_CLIP] and a
non-finite output counts as -LOGIT_CLIP, so the distribution is always proper. The state is the
fingerprint of the longest parsable prefix (`molecules.prefix_states`).
"""

from __future__ import annotations

import numpy as np

from sreinforce.chem.molecules import FP_BITS, _prefix_fp
from sreinforce.chem.vocab import END_ID, N_TOKENS, START_ID, TOKENS
from sreinforce.symbolic.expression import Expression

LOGIT_CLIP = 30.0


def log_softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=-1, keepdims=True)
    return z - np.log(np.exp(z).sum(axis=-1, keepdims=True))


class SymbolicTokenPolicy:
    """pi_sym over the 45 tokens from 45 `Expression`s of the 1024 fingerprint bits."""

    def __init__(self, formulas: list[Expression]) -> None:
        if len(formulas) != N_TOKENS:
            raise ValueError(f"need {N_TOKENS} formulas, got {len(formulas)}")
        self.formulas = formulas

    def log_probs(self, states: np.ndarray) -> np.ndarray:
        """(n, 45) log pi_sym(k | s) for states (n, 1024)."""
        cols = []
        for f in self.formulas:
            v = np.broadcast_to(np.asarray(f.evaluate(states), dtype=np.float64),
                                (states.shape[0],))
            cols.append(np.where(np.isfinite(v), v, -LOGIT_CLIP))
        return log_softmax(np.clip(np.stack(cols, axis=1), -LOGIT_CLIP, LOGIT_CLIP))

    def sample(self, n: int, max_length: int, rng: np.random.Generator
               ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """``n`` token sequences (``<`` .. ``>`` or cut at max_length) and per-token log pi_sym."""
        seqs = [[START_ID] for _ in range(n)]
        logps: list[list[float]] = [[] for _ in range(n)]
        prefixes = [""] * n
        states = np.zeros((n, FP_BITS))
        alive = list(range(n))
        for _ in range(max_length + 1):
            if not alive:
                break
            lp = self.log_probs(states[alive])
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
                prefixes[i] += TOKENS[tok]
                packed = _prefix_fp(prefixes[i])
                if packed is not None:
                    states[i] = np.unpackbits(np.frombuffer(packed, dtype=np.uint8))
            alive = still
        return [np.array(s) for s in seqs], [np.array(x) for x in logps]

