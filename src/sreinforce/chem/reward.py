"""ReLeaSE's logP reward and the fine-tuning's memories (repeat limit, scaffold buckets)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.vocab import in_alphabet

RewardFn = Callable[[list[str]], np.ndarray]


def logp_reward(predict: Callable[[list[str]], np.ndarray], config: ReleaseConfig) -> RewardFn:
    """ReLeaSE's reward: reward_in if low < predicted logP < high, else reward_out; invalid: 0."""
    from sreinforce.chem.molecules import is_valid

    def reward(smiles: list[str]) -> np.ndarray:
        valid = [i for i, s in enumerate(smiles) if in_alphabet(s) and is_valid(s)]
        logp = predict([smiles[i] for i in valid]) if valid else np.zeros(0)
        return logp_payout(len(smiles), valid, logp, config)
    return reward


def logp_payout(n: int, valid: list[int], logp: np.ndarray, config: ReleaseConfig
                ) -> np.ndarray:
    """`logp_reward`'s rewards of ``n`` molecules from the indices of the valid ones and their
    predicted logP (for a caller that has both already)."""
    r = np.full(n, config.reward_invalid)
    if valid:
        inside = (logp > config.logp_low) & (logp < config.logp_high)
        r[valid] = np.where(inside, config.reward_in, config.reward_out)
    return r


class RepeatLimited:
    """``reward_fn`` with memories: the in-range reward of a molecule is paid while its
    bucket holds fewer samples than the bucket's limit; later samples earn reward_out.

    Buckets, counted in call order over the in-range samples: identical molecules (RDKit
    canonical SMILES, or the string itself when RDKit cannot parse it; limit ``repeat_limit``)
    and, REINVENT's diversity filter, identical Bemis-Murcko scaffolds (limit
    ``scaffold_bucket``; acyclic molecules share the empty scaffold) and, Blaschke et al.'s
    compound-similarity memory, the first bucket whose index molecule is at Tanimoto >=
    ``similarity_threshold`` (limit ``similarity_bucket``). A limit of 0 is off.
    ``penalised`` counts the samples paid reward_out by either memory."""

    def __init__(self, reward_fn: RewardFn, config: ReleaseConfig) -> None:
        self.reward_fn, self.config = reward_fn, config
        self.counts: dict[str, int] = {}
        self.scaffolds: dict[str, int] = {}
        self.index_fps: list = []
        self.index_smiles: list[str] = []
        self.index_counts: list[int] = []
        self.penalised = 0

    def state(self) -> dict[str, Any]:
        """The memories as plain data (`set_state` restores them; the fingerprints are
        rebuilt from their molecules)."""
        return {"counts": dict(self.counts), "scaffolds": dict(self.scaffolds),
                "index_smiles": list(self.index_smiles),
                "index_counts": list(self.index_counts), "penalised": self.penalised}

    def set_state(self, state: dict[str, Any]) -> None:
        from sreinforce.chem.molecules import bit_fingerprint

        self.counts, self.scaffolds = dict(state["counts"]), dict(state["scaffolds"])
        self.index_smiles = list(state["index_smiles"])
        self.index_fps = [bit_fingerprint(s) for s in self.index_smiles]
        self.index_counts, self.penalised = list(state["index_counts"]), state["penalised"]

    def _similar_bucket(self, smiles: str) -> int:
        """Count of the similarity bucket ``smiles`` joins, itself included."""
        from sreinforce.chem._rdkit import DataStructs
        from sreinforce.chem.molecules import bit_fingerprint

        fp = bit_fingerprint(smiles)
        if fp is not None and self.index_fps:
            sims = DataStructs.BulkTanimotoSimilarity(fp, self.index_fps)
            hit = next((j for j, v in enumerate(sims)
                        if v >= self.config.similarity_threshold), None)
            if hit is not None:
                self.index_counts[hit] += 1
                return self.index_counts[hit]
        if fp is not None:
            self.index_fps.append(fp)
            self.index_smiles.append(smiles)
            self.index_counts.append(1)
        return 1

    def __call__(self, smiles: list[str]) -> np.ndarray:
        from sreinforce.chem.metrics import scaffold
        from sreinforce.chem.molecules import canonical

        c = self.config
        r = np.array(self.reward_fn(smiles), dtype=float)
        for i in np.flatnonzero(r == c.reward_in):
            key = canonical(smiles[i]) or smiles[i]
            paid = True
            if c.repeat_limit:
                self.counts[key] = self.counts.get(key, 0) + 1
                paid = self.counts[key] <= c.repeat_limit
            if c.scaffold_bucket and paid:
                bucket = scaffold(key)
                self.scaffolds[bucket] = self.scaffolds.get(bucket, 0) + 1
                paid = self.scaffolds[bucket] <= c.scaffold_bucket
            if c.similarity_bucket and paid:
                paid = self._similar_bucket(key) <= c.similarity_bucket
            if not paid:
                r[i] = c.reward_out
                self.penalised += 1
        return r
