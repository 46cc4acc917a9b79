"""Stack-augmented GRU generator (Joulin & Mikolov 2015, as in ReLeaSE's ``stackRNN.py``).

At each step the previous hidden state h_{t-1} sets soft stack controls (push, pop, no-op) and
the value to push; the new stack top is concatenated to the token embedding and fed to a GRU
cell. One step at a time, batched: training with padding and a masked loss, batched sampling.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sreinforce.chem import checkpoint
from sreinforce.chem.vocab import END_ID, N_TOKENS, START_ID, TOKENS


@dataclass
class GeneratorConfig:
    """Sizes of the stack-augmented GRU; the default is sized for one CPU core."""

    hidden: int = 256
    """GRU hidden size (ReLeaSE: 1500)."""
    stack_width: int = 16
    """Width of one stack cell (ReLeaSE: 1500)."""
    stack_depth: int = 64
    """Number of stack cells (ReLeaSE: 200); the bottom cell falls off on push."""
    embedding: int = 64
    """Token embedding size (ReLeaSE: equal to hidden)."""
    max_length: int = 100
    """Sampling stops after this many tokens without ``>`` (the molecule is then invalid)."""

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def stack_update(stack: torch.Tensor, push_value: torch.Tensor,
                 controls: torch.Tensor) -> torch.Tensor:
    """New stack = p_push * push(stack, v) + p_pop * pop(stack) + p_noop * stack.

    ``stack`` (B, depth, width) with index 0 the top, ``push_value`` (B, width), ``controls``
    (B, 3) probabilities in the order push, pop, no-op. Push shifts every cell down one place
    (the bottom one is lost) and writes v on top; pop shifts up and fills the bottom with zeros.
    """
    zeros = stack.new_zeros(stack.shape[0], 1, stack.shape[2])
    pushed = torch.cat((push_value.unsqueeze(1), stack[:, :-1]), dim=1)
    popped = torch.cat((stack[:, 1:], zeros), dim=1)
    c = controls.unsqueeze(-1).unsqueeze(-1)
    return c[:, 0] * pushed + c[:, 1] * popped + c[:, 2] * stack


class StackGRU(nn.Module):
    """Next-token model over the 45-token alphabet; ``step`` is one autoregressive step."""

    def __init__(self, config: GeneratorConfig | None = None) -> None:
        super().__init__()
        self.config = c = config or GeneratorConfig()
        self.embed = nn.Embedding(N_TOKENS, c.embedding)
        self.controls = nn.Linear(c.hidden, 3)
        self.push_value = nn.Linear(c.hidden, c.stack_width)
        self.cell = nn.GRUCell(c.embedding + c.stack_width, c.hidden)
        self.decoder = nn.Linear(c.hidden, N_TOKENS)
        self.grammar = False
        """With ``grammar`` the model is the masked policy (`ReleaseConfig.grammar_mask`): it
        samples and scores every token under `grammar.allowed_next` (not saved with the
        weights: a setting of the run)."""

    def initial_state(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        c = self.config
        return (torch.zeros(batch, c.hidden), torch.zeros(batch, c.stack_depth, c.stack_width))

    def step(self, token: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor]
             ) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        """Logits (B, 45) of the next token after ``token`` (B,), and the new state."""
        h, stack = state
        controls = F.softmax(self.controls(h), dim=-1)
        stack = stack_update(stack, torch.tanh(self.push_value(h)), controls)
        x = torch.cat((self.embed(token), stack[:, 0]), dim=-1)
        h = self.cell(x, h)
        return self.decoder(h), (h, stack)

    def forward(self, ids: torch.Tensor, legal: torch.Tensor | None = None,
                steps: torch.Tensor | None = None) -> torch.Tensor:
        """Logits (B, T-1, 45) predicting ids[:, 1:] from ids[:, :-1] (teacher forcing).

        With ``steps`` (B,), the number of predictions of each row that count (its unpadded
        length - 1), a row is advanced only while they last and its later logits are 0: the
        rows run longest first, and step t computes only the rows still running (work in
        proportion to the tokens, not B times the longest row; each row's numbers are the
        same). With ``grammar`` (or a given ``legal`` mask, (B, T-1, 45) from `legal_mask`)
        the tokens the mask forbids get the logit MASKED_LOGIT: their probability is 0
        exactly and the KL and entropy sums stay finite."""
        B, T = ids.shape
        if steps is None:
            steps = torch.full((B,), T - 1, dtype=torch.long)
        steps = steps.long()
        order = torch.argsort(steps, descending=True, stable=True)
        running = (steps[order][None, :] > torch.arange(T - 1)[:, None]).sum(1).tolist()
        sorted_ids = ids[order]
        state = self.initial_state(B)
        out = []
        for t, n in enumerate(running):
            if n == 0:
                break
            logits, state = self.step(sorted_ids[:n, t], (state[0][:n], state[1][:n]))
            out.append(F.pad(logits, (0, 0, 0, B - n)) if n < B else logits)
        logits = (torch.stack(out, dim=1) if out
                  else torch.zeros(B, 0, N_TOKENS))
        if logits.shape[1] < T - 1:
            logits = F.pad(logits, (0, 0, 0, T - 1 - logits.shape[1]))
        logits = logits[torch.argsort(order)]
        if legal is None and self.grammar:
            legal = legal_mask(ids)
        if legal is not None:
            logits = logits.masked_fill(~legal, MASKED_LOGIT)
        return logits

    def token_logp(self, ids: torch.Tensor, mask: torch.Tensor, full: bool = False,
                   legal: torch.Tensor | None = None) -> Any:
        """log pi(a_t | prefix) of each target token, (B, T-1), zero where padded; with
        ``full`` also the log-probabilities of every token at every position, (B, T-1, V)
        (uniform where padded)."""
        logp = F.log_softmax(self(ids, legal, steps=mask[:, 1:].sum(1)), dim=-1)
        target = ids[:, 1:]
        chosen = logp.gather(-1, target.unsqueeze(-1)).squeeze(-1) * mask[:, 1:]
        return (chosen, logp) if full else chosen

    def nll(self, ids: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Mean negative log-likelihood per (unpadded) predicted token."""
        return -self.token_logp(ids, mask).sum() / mask[:, 1:].sum()

    @torch.no_grad()
    def sample(self, n: int, generator: torch.Generator | None = None, grammar: bool = False,
               with_legal: bool = False) -> tuple[np.ndarray, ...]:
        """``n`` sequences sampled in one batch: ids (n, T) starting with ``<`` and a mask.

        The mask covers ``<`` through the first ``>``; a row that never emits ``>`` is cut at
        ``max_length`` tokens (its SMILES is then treated as invalid by the callers). With
        ``grammar`` (or the model's ``grammar``), each draw is from the softmax over the tokens
        `grammar.allowed_next` permits. ``with_legal`` adds a third array, (n, T-1, 45): row t
        is the mask the draw of token t+1 used (all True after a row ended, or without the
        grammar mask): `legal_mask` of the batch without parsing it again (`train.policy_step`).
        """
        trackers = None
        if grammar or self.grammar:
            from sreinforce.chem.grammar import GrammarTracker

            trackers = [GrammarTracker() for _ in range(n)]
        # Only the rows still running go through the network (``rows``: their indices, in
        # order); a finished row draws '>' with probability 1. The draw is over all n rows,
        # so the generator's stream, and each running row's numbers, are those of a loop
        # that advances every row. The network steps blocks of at most SAMPLE_BLOCK rows (the
        # running rows of each block of the batch, in order): a row's numbers do not depend
        # on the rows beside it, and a block's state (4 MB) stays in cache where the whole
        # batch's (41 MB for 10,000 rows) is written to fresh memory at every step: 10,000
        # molecules take 29-44% less time (benchmarks/bench_chem_sample.py).
        blocks = [(torch.arange(a, min(a + SAMPLE_BLOCK, n)), self.initial_state(
            min(a + SAMPLE_BLOCK, n) - a)) for a in range(0, n, SAMPLE_BLOCK)]
        token = torch.full((n,), START_ID, dtype=torch.long)
        ids = [token]
        rows = torch.arange(n)
        alive = torch.ones(n, dtype=torch.bool)
        masks = [alive.clone()]
        finished = torch.zeros(n, N_TOKENS)
        finished[:, END_ID] = 1.0
        drawn_masks: list[tuple[torch.Tensor, np.ndarray]] = []
        for _ in range(self.config.max_length + 1):
            outs = [self.step(token[r], st) for r, st in blocks]
            logits = outs[0][0] if len(outs) == 1 else torch.cat([o[0] for o in outs])
            if trackers is not None:
                from sreinforce.chem.grammar import allowed_next

                allowed = np.stack([allowed_next(trackers[i]) for i in rows.tolist()])
                if with_legal:
                    drawn_masks.append((rows, allowed))
                logits = logits.masked_fill(~torch.from_numpy(allowed), float("-inf"))
            probs = finished.clone()
            probs[rows] = F.softmax(logits, dim=-1)
            token = torch.multinomial(probs, 1, generator=generator)[:, 0]
            token[~alive] = END_ID
            going = token[rows] != END_ID
            if trackers is not None:
                drawn = token.tolist()
                for i in rows[going].tolist():
                    trackers[i].push(TOKENS[drawn[i]])
            ids.append(token)
            masks.append(alive.clone())
            alive = alive & (token != END_ID)
            rows = rows[going]
            kept = []
            for (r, _), (_, (h, stack)) in zip(blocks, outs, strict=True):
                g = token[r] != END_ID
                if bool(g.any()):
                    kept.append((r[g], (h[g], stack[g])))
            blocks = kept
            if len(rows) == 0:
                break
        ids_np, mask_np = torch.stack(ids, 1).numpy(), torch.stack(masks, 1).numpy()
        if not with_legal:
            return ids_np, mask_np
        legal = np.ones((n, ids_np.shape[1] - 1, N_TOKENS), dtype=bool)
        for t, (r, allowed) in enumerate(drawn_masks):
            legal[r.numpy(), t] = allowed
        return ids_np, mask_np, legal


#: Rows the sampler's network steps at once (`StackGRU.sample`).
SAMPLE_BLOCK = 1024

#: The logit of a token the grammar mask forbids: finite, so that 0 * log 0 terms are 0.
MASKED_LOGIT = -1e9


def legal_mask(ids: torch.Tensor, known: list[np.ndarray | None] | None = None
               ) -> torch.Tensor:
    """The grammar mask of a padded batch (B, T) of sequences, (B, T-1, 45): row t is
    `grammar.allowed_next` after ``ids[b, 1:t+1]`` through each sequence's end or first syntax
    error (`grammar.legal_next`), every token after it; the target token ``ids[b, t+1]`` is
    always allowed, so a sequence drawn without the mask (S-ReLeaSE's formula steps) keeps a
    finite log-probability. ``known[b]``, where given, is row b's masks through its end
    (``>``), as the masked sampler drew it (`StackGRU.sample`'s ``with_legal``): the rows
    legal_next would compute, not parsed again."""
    from sreinforce.chem.grammar import legal_next

    ids_np = ids.numpy()
    legal = np.ones((ids_np.shape[0], ids_np.shape[1] - 1, N_TOKENS), dtype=bool)
    for b, row in enumerate(ids_np):
        ok = known[b] if known is not None and b < len(known) else None
        if ok is None:
            ok, _ = legal_next(row)
        legal[b, :len(ok)] = ok
    legal[np.arange(len(ids_np))[:, None], np.arange(ids_np.shape[1] - 1)[None, :],
          ids_np[:, 1:]] = True
    return torch.from_numpy(legal)


def save(model: StackGRU, path, meta: dict | None = None) -> None:
    checkpoint.save(model, path, meta)


def load(path) -> tuple[StackGRU, dict]:
    return checkpoint.load(path, StackGRU, GeneratorConfig)
