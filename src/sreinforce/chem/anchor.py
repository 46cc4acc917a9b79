"""The forward-KL anchor of the fine-tuning: molecules of the frozen pretrained generator that
earn the in-range reward, each used once (`ReleaseConfig.anchor_coef`, docs/chem.md).

The KL penalty (`train.prior_kl`) is measured on the fine-tuned generator's own samples: it is
mode-seeking, so the generator may keep a few of the prior's modes at a small cost. The anchor
is the other direction: the likelihood of the prior's own good molecules, so dropping any of
them costs. Its optimum alone is the prior conditioned on the reward, each distinct molecule
counted once (a molecule already used is skipped, which flattens the prior's repeats).
"""

from __future__ import annotations

import numpy as np
import torch

from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.generator import StackGRU
from sreinforce.chem.reward import RewardFn
from sreinforce.chem.vocab import finished_smiles

CHUNK = 50


class PriorAnchor:
    """Draws each step's anchor molecules from ``prior`` with a stream of its own."""

    def __init__(self, prior: StackGRU, reward_fn: RewardFn, config: ReleaseConfig) -> None:
        self.prior, self.reward_fn, self.config = prior, reward_fn, config
        # its own stream: a run without the anchor draws exactly what it drew before
        seed = int(np.random.SeedSequence([config.seed, 0xA7C4]).generate_state(1)[0])
        self.gen = torch.Generator().manual_seed(seed)
        self.used: set[str] = set()
        self.drawn = 0
        self._pool: list[np.ndarray] = []

    def state(self) -> dict:
        """Where the stream stands, as plain data (`set_state` restores it)."""
        return {"gen": self.gen.get_state(), "used": sorted(self.used), "drawn": self.drawn,
                "pool": [s.tolist() for s in self._pool]}

    def set_state(self, state: dict) -> None:
        self.gen.set_state(state["gen"])
        self.used, self.drawn = set(state["used"]), state["drawn"]
        self._pool = [np.array(s, dtype=np.int64) for s in state["pool"]]

    def draw(self) -> list[np.ndarray]:
        """Up to ``anchor_batch`` new in-range molecules of the next ``anchor_draw`` prior
        samples. The prior samples ``CHUNK`` steps' draws in one batch (the same molecules
        one at a time would be 3x slower: the sampler is autoregressive)."""
        from sreinforce.chem.molecules import canonical

        n = self.config.anchor_draw
        if len(self._pool) < n:
            ids, mask = self.prior.sample(n * CHUNK, generator=self.gen)
            self._pool += [row[m] for row, m in zip(ids, mask, strict=True)]
        seqs, self._pool = self._pool[:n], self._pool[n:]
        smiles = [finished_smiles(s) for s in seqs]
        rewards = self.reward_fn(smiles)
        self.drawn += len(seqs)
        out = []
        for seq, smi, r in zip(seqs, smiles, rewards, strict=True):
            if r != self.config.reward_in:
                continue
            key = canonical(smi) or smi
            if key in self.used:
                continue
            self.used.add(key)
            out.append(seq)
            if len(out) == self.config.anchor_batch:
                break
        return out
