"""The sampler before packing, the reference of tests/test_chem_packed.py and
benchmarks/bench_chem_packed.py: every row advances every step, finished rows draw too."""

import numpy as np
import torch
import torch.nn.functional as F

from sreinforce.chem.grammar import GrammarTracker, allowed_next
from sreinforce.chem.vocab import END_ID, START_ID, TOKENS


@torch.no_grad()
def full_loop_sample(model, n, gen, grammar):
    """n rows from ``model`` (unmasked itself), masked by the grammar if ``grammar``."""
    state = model.initial_state(n)
    token = torch.full((n,), START_ID, dtype=torch.long)
    ids, alive = [token], torch.ones(n, dtype=torch.bool)
    trackers = [GrammarTracker() for _ in range(n)]
    for _ in range(model.config.max_length + 1):
        logits, state = model.step(token, state)
        if grammar:
            ok = np.ones((n, len(TOKENS)), dtype=bool)
            for i in torch.nonzero(alive)[:, 0].tolist():
                ok[i] = allowed_next(trackers[i])
            logits = logits.masked_fill(~torch.from_numpy(ok), float("-inf"))
        token = torch.multinomial(F.softmax(logits, -1), 1, generator=gen)[:, 0]
        token = torch.where(alive, token, torch.full_like(token, END_ID))
        for i in torch.nonzero(alive & (token != END_ID))[:, 0].tolist():
            trackers[i].push(TOKENS[int(token[i])])
        ids.append(token)
        alive = alive & (token != END_ID)
        if not alive.any():
            break
    return torch.stack(ids, 1).numpy()
