"""Packed teacher forcing and sampling (`StackGRU.forward` with ``steps``, `StackGRU.sample`):
only the rows still running go through the GRU, and nothing a caller reads changes."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from chem_reference import full_loop_sample

from sreinforce.chem.generator import GeneratorConfig, StackGRU
from sreinforce.chem.vocab import END_ID, encode, pad_ids

SMALL = GeneratorConfig(hidden=32, stack_width=4, stack_depth=8, embedding=8, max_length=30)


@pytest.mark.parametrize("grammar", [False, True])
def test_packed_sampling_draws_what_the_full_loop_draws(grammar):
    torch.manual_seed(1)
    model = StackGRU(SMALL)
    model.grammar = grammar
    got, mask = model.sample(64, generator=torch.Generator().manual_seed(5))
    model.grammar = False
    want = full_loop_sample(model, 64, torch.Generator().manual_seed(5), grammar)
    assert np.array_equal(got, want)
    lengths = mask.sum(1)
    assert lengths.min() < lengths.max()  # rows finish at different steps: packing was used
    assert (got[np.arange(64), lengths - 1][lengths <= SMALL.max_length] == END_ID).all()


@pytest.mark.parametrize("grammar", [False, True])
def test_sampling_in_blocks_draws_what_one_block_draws(monkeypatch, grammar):
    """The sampler steps the network over blocks of SAMPLE_BLOCK rows: the same tokens as
    the full loop over the whole batch."""
    from sreinforce.chem import generator

    torch.manual_seed(1)
    model = StackGRU(SMALL)
    model.grammar = False
    want = full_loop_sample(model, 64, torch.Generator().manual_seed(6), grammar)
    monkeypatch.setattr(generator, "SAMPLE_BLOCK", 5)  # 13 blocks, the last of 4 rows
    model.grammar = grammar
    got, mask = model.sample(64, generator=torch.Generator().manual_seed(6))
    assert np.array_equal(got, want)
    lengths = mask.sum(1)
    assert lengths.min() < lengths.max()  # blocks shrink as their rows end


def test_sampled_grammar_masks_are_legal_mask_of_the_batch():
    """`StackGRU.sample(with_legal=True)` returns the masks its draws used; through each
    sequence's end they are `legal_mask`'s rows, so `legal_mask(ids, known)` (the policy
    step's) equals the mask computed from the ids alone, cut rows and padding included."""
    from sreinforce.chem import weights
    from sreinforce.chem.generator import legal_mask
    from sreinforce.chem.train import nn_sample

    model, _ = weights.generator()  # the shipped one: it ends most molecules under the mask
    model.grammar = True
    seqs, _, known = nn_sample(model, 40, torch.Generator().manual_seed(2), with_legal=True)
    cut = [k is None for k in known]
    assert 0 < sum(cut) < len(seqs)  # both kinds: ended (masks kept) and cut at max_length
    ids, _ = pad_ids(seqs + [np.array(encode("CCO"))])  # a row with no known masks
    ids_t = torch.from_numpy(ids)
    want = legal_mask(ids_t)
    assert torch.equal(legal_mask(ids_t, known), want)
    assert not bool(want.all())  # the mask forbids something
    plain, none = nn_sample(model, 3, torch.Generator().manual_seed(2))  # the old shape
    assert none is None and len(plain) == 3


def test_packed_teacher_forcing_matches_the_full_pass_and_zeroes_padding():
    torch.manual_seed(2)
    model = StackGRU(SMALL)
    seqs = [np.array(encode(s)) for s in ("CCO", "c1ccccc1C(=O)N", "C", "CC(C)(C)Br")]
    ids, mask = (torch.from_numpy(a) for a in pad_ids(seqs))
    steps = mask[:, 1:].sum(1)
    full = model(ids)  # every row, every position
    packed = model(ids, steps=steps)
    real = mask[:, 1:].bool()
    assert torch.allclose(packed[real], full[real], atol=1e-5)
    assert (packed[~real] == 0).all()
    # the gradient of the masked log-likelihood is the full pass's
    grads = []
    for kw in ({}, {"steps": steps}):
        model.zero_grad()
        lp = F.log_softmax(model(ids, **kw), -1).gather(-1, ids[:, 1:, None])[..., 0]
        (lp * mask[:, 1:]).sum().backward()
        grads.append([p.grad.clone() for p in model.parameters()])
    for a, b in zip(*grads, strict=True):
        assert torch.allclose(a, b, atol=1e-5)
    # token_logp packs by itself: its log-likelihood is the full pass's
    want = (F.log_softmax(full, -1).gather(-1, ids[:, 1:, None])[..., 0] * mask[:, 1:]).sum()
    assert float(model.token_logp(ids, mask).sum()) == pytest.approx(float(want), abs=1e-4)
